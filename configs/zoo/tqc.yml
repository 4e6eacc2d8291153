# rl-zoo3 hyperparameters of TQC (sb3-contrib) on ExcavGym/UR5Dig-v0 (from scratch).
# The values are agents.algos.DEFAULTS["tqc"].
#   python -m rl_zoo3.train --algo tqc --env ExcavGym/UR5Dig-v0 --gym-packages excav_gym \
#       --conf-file configs/zoo/tqc.yml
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
  top_quantiles_to_drop_per_net: 2
  policy_kwargs: "dict(net_arch=[256, 256], n_quantiles=25, n_critics=2)"
