# rl-zoo3 hyperparameters of PPO on ExcavGym/UR5Dig-v0 (from scratch). The values are
# agents.algos.DEFAULTS["ppo"].
#   python -m rl_zoo3.train --algo ppo --env ExcavGym/UR5Dig-v0 --gym-packages excav_gym \
#       --conf-file configs/zoo/ppo.yml
ExcavGym/UR5Dig-v0:
  n_timesteps: !!float 1e5
  policy: 'MlpPolicy'
  n_envs: 1
  env_kwargs:
    cost_as_penalty: 5.0
  learning_rate: !!float 3e-4
  n_steps: 1024
  batch_size: 128
  n_epochs: 10
  gamma: 0.99
  policy_kwargs: "dict(net_arch=[128, 128])"
