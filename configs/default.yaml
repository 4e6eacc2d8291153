# train.py's built-in default job (agents.config.TrainConfig defaults), resolved.
# Use as a starting point: python train.py --config configs/default.yaml
# Every key is checked: a key that does not exist is an error naming it.
algo: td3
warmstart: bc+demos
timesteps: 10000
n_envs: 1
seed: 0
train_terrains: [wide]
checkpoint_every: 2000
residual_scale: 0.3
td3_noise: 0.02
td3_noise_steps: 1.0   # correlation time of TD3's noise in control steps (1: white)
cost_penalty: 5.0
# the rule cost as a constraint: penalty (the fixed cost_penalty) or lagrangian (the
# multiplier, from cost_penalty, adapted to keep the episode cost under cost_budget)
constraint: penalty
cost_budget: 0.05
lagrange_lr: 10.0
lagrange_update_episodes: 4
lagrange_max: 100.0
lagrange_cost_source: training
lagrange_probe_episodes: 4
algo_kwargs: {}
# the planner expert (agents.config.ExpertConfig): demonstrations, DAgger labels,
# the residual mode and the evaluation's planner
expert:
  kbf_margin: 0.22
  min_band: 0.06
  objective: length
  n_starts: 6
  max_iter: 150
  entry_offsets: [0.0, -0.03, 0.03, -0.06]
  speed_frac: 0.75
  kp: 4.0
  pre_entry: 0.015
  lift_frac: 0.7
  exit_length: 0.01
  ramp: 0.3
  floor: 0.2
  path_points: 600
  clearance: [0.05, 0.07, 0.03, 0.005]
  lift_heading_deg: 115.0
  lift_turn: 0.04
  seed: 0
  push_margin: 0.1
  exit_heading_margin_deg: 0.0
  smooth_entry: true
  box: restart            # SLSQP trust region of the expert's plans (moving | restart; restart: fewer failed digs in the trench)
demos:
  episodes: 400
  workers: 2
  seed: 1000
  noise: 0.03
  file: null
  backend: process
  ray_address: null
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
  terrains: [flat, slope, random]
  every: 2000
  curve_episodes: 10
  plot_paths: 3
  shield: true   # also the final policy through the rule shield (excav_gym/shield.py), its own row
# the environment of training, evaluation and demonstrations
# (excav_gym.envs.config.EnvConfig; task.terrain_weights are replaced by the kinds drawn)
env:
  robot:
    wrist_2: -1.5707963267948966
    wrist_3: 0.0
    position_lower: [-3.141592653589793, -3.141592653589793, -3.141592653589793, -6.283185307179586]
    position_upper: [3.141592653589793, 0.0, 3.141592653589793, 6.283185307179586]
    velocity_limit: [3.15, 3.15, 3.15, 3.2]
    velocity_cap: 0.3
    acceleration_limit: 1.0
    bucket:
      width: 0.08
      plate_length: 0.07
      back_height: 0.0714
      volume: 0.0004
      plate_thickness: 0.004
      mount_offset: [-0.01, 0.15]
      mass: 0.35
  rules:
    entry_translation_cone: 1.3089969389957472
    exit_translation_cone: 1.3089969389957472
    entry_heading_cone: 1.3089969389957472
    exit_heading_cone: 1.0471975511965976
    surface_tol: 0.002
    turn_tol: 0.001
    heading_turn_tol: 0.001
    push_tol: 0.0
    below_surface_eps: 0.0001
  task:
    terrain_weights: [1.0, 1.0, 1.0]
    flat_z: [-0.08, 0.02]
    slope_z: [-0.06, 0.0]
    slope_deg: [-12.0, 12.0]
    random_z: [-0.07, -0.01]
    random_amplitude: [0.005, 0.025]
    random_length_scale: 0.12
    random_tilt_deg: 5.0
    start_x: [0.55, 0.85]
    swing: [0.0, 0.0]
    start_clearance: [0.02, 0.06]
    start_heading_deg: [-145.0, -125.0]
    target_lo: [1.0, 2.5]
    target_width: 0.5
    min_fill: 0.1
    entry_depth: 0.005
    joint_limit_margin: 0.001
    soil:
      density: [800.0, 1400.0]
      friction_angle: [0.4886921905584123, 0.6632251157578453]
      cohesion: [0.0, 500.0]
      repose_angle: [0.5235987755982988, 0.6981317007977318]
      soil_metal_friction: [0.2617993877991494, 0.4363323129985824]
      surcharge: [0.0, 0.0]
  reward:
    progress: 2.0
    overfill: 2.0
    success: 10.0
    failure: 1.0
    time: 0.01
    effort: 0.01
    cost: 0.0
  substeps: 24
  horizon: 150
  profile_points: 16
  profile_range: [0.25, 0.1]
  grid_x: [0.1, 1.1]
  grid_y: [-0.4, 0.4]
  grid_resolution: 0.01
  height_range: [-0.4, 0.3]
  sync_tol: 0.005
  min_speed: 0.001
  swept_slices: 5
  solver_iterations: 20
