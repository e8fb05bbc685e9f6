scenario:
  num_uavs: 3
  num_users: 9
  slots_per_frame: 100
  decisions_per_frame: 10
  frames_per_episode: 100
  slot_duration: 0.001
  motion: constant_acceleration
  max_acceleration_axis: 2.0
  max_velocity_axis: 10.0
  area_center_x: 25.0
  area_center_y: 25.0
  area_radius: 50.0
  altitude_min: 5.0
  altitude_max: 100.0
  user_mobility: gauss_markov
  user_max_velocity_axis: 5.0
  gauss_markov_memory: 0.8
  gauss_markov_sigma: 2.0
  channel:
    lambertian_order: 1.0
    half_power_angle_deg: null
    pd_area: 0.0001
    filter_gain: 1.0
    refractive_index: 1.5
    field_of_view_deg: 60.0
    responsivity: 0.53
    bandwidth: 20000000.0
    noise_psd: 1.0e-22
    inter_cell_interference: false
  comp: true
  max_users_per_uav: 3
  min_link_power: 0.1
  max_uav_power: 12.0
  max_total_power: 36.0
  min_user_rate: 100.0
  alpha: 0.8
  outage_penalty: 2.0
  reward_rate_reference: channel
  global_reward: interference
  dtype: float32
algo:
  name: modified
  family: ddpg
  critic: decentralized
  twin_global_critic: true
  policy_delay: 2
  twin_local_critic: false
  target_noise: 0.2
  target_noise_clip: 0.5
train:
  total_decisions: 20000
  num_envs: 8
  init_random_decisions: 800
  updates_per_decision: 0.25
  batch_size: 64
  buffer_size: 50000
  actor_hidden:
  - 64
  - 64
  local_critic_hidden:
  - 64
  - 64
  global_critic_hidden:
  - 128
  - 64
  lr_actor: 9.0e-05
  lr_critic: 0.00034
  gamma: 0.999
  n_step: 10
  tau: 0.05
  exploration_sigma_init: 0.32
  exploration_sigma_end: 0.05
  exploration_anneal_fraction: 0.6
  actor_saturation_penalty: 0.0
  eval_every_frames: 25
  eval_envs: 8
  final_eval_envs: 32
  eval_seed: 10000
  checkpoint_every_frames: 20
  device: cpu
  threads: 1
  evaluation_worker: true
  seeds: 1
logger:
  backend: csv
  project: uavvlc
  wandb_mode: offline
control:
  motion: agents
  allocation: agents
design:
  waypoint: none
  waypoint_range: 25.0
  relative_features: true
  demonstrations: 0
  demonstration_noise: 0.3
  bc_weight: 0.0
  residual: heuristic
  residual_scale: 0.3
  residual_base_margin: 5.0
  residual_init: 0.01
  critic_burn_in: 1000
  action_penalty: 0.1
seed: 2
experiment: null
resume: null
progress: false
