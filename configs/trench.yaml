# train.py --env trench: the trench job's defaults (agents.trench_train.TrenchTrainConfig), resolved.
# A dig scheduler on ExcavGym/UR5Trench-v0: one env step = one dig cycle, so timesteps,
# checkpoint_every and eval_every count cycles. Use as a starting point:
#   python train.py --env trench --config configs/trench.yaml --out runs/trench-sac
# Every key is checked: a key that does not exist is an error naming it. env is the
# UR5Trench-v0 configuration (excav_gym.envs.trench_cycle.TrenchConfig); it differs from
# the env's defaults in objective: length (the planner objective of every dig) and
# w_cost: 0.5 (the rule cost in the reward).
algo: sac
warmstart: bc+demos
timesteps: 800
seed: 0
terrain: train
checkpoint_every: 250
demo_episodes: 20
demo_seed: 5000
demos_file: null
demo_teacher: procedure
rollout_kbf: [3.0, 3.5]
rollout_entry_offsets: [0.0, 0.01]
demo_workers: 2
runway: 0.2
eval_every: 200
curve_episodes: 12
curve_seed: 7000
deploy: best
algo_kwargs: {}
bc:
  epochs: 300
  batch_size: 64
  lr: 0.001
  ppo_log_std: -1.0
  sac_log_std: -1.5
  critic_steps: 300
  dagger_rounds: 0
  dagger_episodes: 8
  dagger_beta: 0.3
  reg_alpha: 0.0
  reg_norm: q
  freeze_steps: 100
  actor_lr_scale: 0.3
  anchor: 10.0
env:
  region: [0.4, 0.8]
  target_height: -0.12
  tolerance: 0.005
  region_half_width: 0.02
  profile_points: 21
  max_cycles: 12
  entry_range: [0.42, 0.85]
  kbf_range: [1.0, 4.0]
  kbf_band: 0.03
  start_clearance: 0.04
  start_heading_deg: -135.0
  ready_r: 0.55
  ready_height: 0.12
  lift_height: 0.1
  carry_heading_deg: 130.0
  dump_r: 0.55
  dump_swing: -0.5
  dump_height: 0.1
  dump_heading_deg: -135.0
  infeasible_time: 10.0
  objective: length
  n_starts: 2
  max_iter: 60
  entry_offsets: [0.0]
  w_removed: 1.0
  w_time: 0.02
  infeasible_penalty: 1.0
  w_cost: 0.5
  obs_history: false
  soil:
    density: 1000.0
    friction_angle: 0.5585053606381855
    cohesion: 200.0
    repose_angle: 0.6108652381980153
    soil_metal_friction: 0.3490658503988659
    surcharge: 0.0
