# rl-zoo3 hyperparameters of TD3 on ExcavGym/UR5Dig-v0 (from scratch; train.py's warm
# starts are not part of the zoo). The values are agents.algos.DEFAULTS["td3"], Gaussian
# exploration noise 0.1 (train.py's --warmstart none).
#   python -m rl_zoo3.train --algo td3 --env ExcavGym/UR5Dig-v0 --gym-packages excav_gym \
#       --conf-file configs/zoo/td3.yml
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
  noise_type: 'normal'
  noise_std: 0.1
  policy_kwargs: "dict(net_arch=[256, 256])"
