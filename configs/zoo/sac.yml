# rl-zoo3 hyperparameters of SAC on ExcavGym/UR5Dig-v0 (from scratch; train.py's warm
# starts are not part of the zoo). The values are agents.algos.DEFAULTS["sac"].
#   python -m rl_zoo3.train --algo sac --env ExcavGym/UR5Dig-v0 --gym-packages excav_gym \
#       --conf-file configs/zoo/sac.yml
# env_kwargs: the training reward of train.py (the rule cost as a penalty, lambda 5).
ExcavGym/UR5Dig-v0:
  n_timesteps: !!float 1e5
  policy: 'MlpPolicy'
  env_kwargs:
    cost_as_penalty: 5.0
  learning_rate: !!float 3e-4
  buffer_size: 200000
  batch_size: 256
  learning_starts: 1000
  gamma: 0.99
  ent_coef: 'auto_0.05'
  policy_kwargs: "dict(net_arch=[256, 256])"
