# train.py's built-in default job (agents.config.TrainConfig defaults), resolved.
# Use as a starting point: python train.py --config configs/default.yaml
# Every key is checked: a key that does not exist is an error naming it.
algo: td3
warmstart: bc+demos
timesteps: 10000
n_envs: 1
seed: 0
train_terrains:
- flat
- slope
checkpoint_every: 2000
residual_scale: 0.3
td3_noise: 0.02
cost_penalty: 5.0
algo_kwargs: {}
expert: {}
demos:
  episodes: 400
  workers: 2
  seed: 1000
  noise: 0.03
  file: null
bc:
  epochs: 200
  batch_size: 256
  lr: 0.001
  ppo_log_std: -1.0
  sac_log_std: -1.5
  critic_steps: 2000
  dagger_rounds: 0
  dagger_episodes: 8
  dagger_beta: 0.3
  reg_alpha: 0.05
  reg_norm: q
  freeze_steps: 2000
  actor_lr_scale: 0.1
  anchor: 10.0
eval:
  episodes: 8
  seed: 100000
  terrains:
  - flat
  - slope
  - random
  every: 2000
  curve_episodes: 10
  plot_paths: 3
