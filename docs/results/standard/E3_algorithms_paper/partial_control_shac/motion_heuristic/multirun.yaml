hydra:
  run:
    dir: outputs/${now:%Y-%m-%d}/${now:%H-%M-%S-%f}_${algo.name}_seed${seed}
  sweep:
    dir: /work/runs/PC_shac/motion_heuristic
    subdir: ${hydra.job.num}_${short_dirname:${hydra.job.override_dirname}}
  launcher:
    _target_: hydra_plugins.hydra_joblib_launcher.joblib_launcher.JoblibLauncher
    n_jobs: 1
    backend: null
    prefer: processes
    require: null
    verbose: 0
    timeout: null
    pre_dispatch: 2*n_jobs
    batch_size: auto
    temp_folder: null
    max_nbytes: null
    mmap_mode: r
  sweeper:
    _target_: hydra._internal.core_plugins.basic_sweeper.BasicSweeper
    max_batch_size: null
    params:
      algo: modified,modified_team,maddpg,dec_maddpg,ddpg,masac,isac,mappo,ippo,shac
  help:
    app_name: uavvlc.train
    header: "python -m uavvlc.train [group=option ...] [key=value ...]: one training\
      \ run into Hydra's run\nfolder (outputs/); -m for a sweep (-m algo=modified,masac\
      \ seed=0,1,2). Examples:\n  python -m uavvlc.train train=smoke algo=mappo  \
      \        a try in seconds\n  python -m uavvlc.train scenario=L1 train=standard\
      \      a ladder rung at the judged budget\n  python -m uavvlc.train \"logger=[csv,wandb,tensorboard]\"\
      \ dashboards\n  python -m uavvlc.train -m +experiment=algorithms budget=standard\
      \   the paper's E3\nEvery key, its default and its meaning: docs/keys.md (python\
      \ -m uavvlc.learn.compose.keys).\n"
    footer: 'Guides: README.md, docs/usage.md (commands), docs/algorithms.md (the
      families), docs/keys.md (keys).

      '
    template: '${hydra.help.header}

      == Configuration groups ==

      Compose your configuration from those groups (group=option)


      $APP_CONFIG_GROUPS


      == Config ==

      Override anything in the config (foo.bar=value)


      $CONFIG


      ${hydra.help.footer}

      '
  hydra_help:
    template: 'Hydra (${hydra.runtime.version})

      See https://hydra.cc for more info.


      == Flags ==

      $FLAGS_HELP


      == Configuration groups ==

      Compose your configuration from those groups (For example, append hydra/job_logging=disabled
      to command line)


      $HYDRA_CONFIG_GROUPS


      Use ''--cfg hydra'' to Show the Hydra config.

      '
    hydra_help: ???
  hydra_logging:
    version: 1
    formatters:
      simple:
        format: '[%(asctime)s][HYDRA] %(message)s'
    handlers:
      console:
        class: logging.StreamHandler
        formatter: simple
        stream: ext://sys.stdout
    root:
      level: INFO
      handlers:
      - console
    loggers:
      logging_example:
        level: DEBUG
    disable_existing_loggers: false
  job_logging:
    version: 1
    formatters:
      simple:
        format: '[%(asctime)s][%(name)s][%(levelname)s] - %(message)s'
    handlers:
      console:
        class: logging.StreamHandler
        formatter: simple
        stream: ext://sys.stdout
      file:
        class: logging.FileHandler
        formatter: simple
        filename: ${hydra.runtime.output_dir}/${hydra.job.name}.log
    root:
      level: INFO
      handlers:
      - console
      - file
    disable_existing_loggers: false
  env: {}
  mode: MULTIRUN
  searchpath: []
  callbacks:
    sweep_check:
      _target_: uavvlc.learn.run.sweep_check.SweepCheck
    run_folder:
      _target_: uavvlc.learn.run.run_folder_check.RunFolderCheck
    failed_jobs:
      _target_: uavvlc.learn.run.sweep_status.FailedJobsExitStatus
  output_subdir: .hydra
  overrides:
    hydra:
    - hydra.launcher.n_jobs=1
    - hydra.sweep.dir=/work/runs/PC_shac/motion_heuristic
    - hydra.mode=MULTIRUN
    task:
    - budget=standard
    - algo=shac
    - progress=False
    - +experiment=algorithms
    - control.motion=heuristic
  job:
    name: train
    chdir: null
    override_dirname: +experiment=algorithms,algo=shac,budget=standard,control.motion=heuristic,progress=False
    id: ???
    num: ???
    config_name: config
    env_set: {}
    env_copy: []
    config:
      override_dirname:
        kv_sep: '='
        item_sep: ','
        exclude_keys: []
  runtime:
    version: 1.3.8
    version_base: '1.3'
    cwd: /tmp/snap
    config_sources:
    - path: hydra.conf
      schema: pkg
      provider: hydra
    - path: /tmp/snap/conf
      schema: file
      provider: main
    - path: ''
      schema: structured
      provider: schema
    output_dir: ???
    choices:
      experiment: algorithms
      budget: standard
      budget_seeds@_global_: standard_algorithms
      logger: csv
      train: standard
      algo: shac
      scenario: default
      hydra/env: default
      hydra/callbacks: null
      hydra/job_logging: default
      hydra/hydra_logging: default
      hydra/hydra_help: default
      hydra/help: default
      hydra/sweeper: basic
      hydra/launcher: joblib
      hydra/output: default
  verbose: false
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
  differentiable: false
  surrogate:
    kind: sigmoid
    fov_temperature: 0.02
    outage_temperature: 0.02
    outage_hedge: true
algo:
  name: shac
  family: shac
  window_frames: 10
  lmbda: 0.95
  critic_iterations: 8
  critic_minibatches: 4
  target_tau: 0.2
  max_grad_norm: 1.0
  exploration: false
  temperature_end: null
train:
  total_decisions: 120000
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
  gamma: 0.99
  n_step: 1
  tau: 0.0055
  exploration_sigma_init: 0.32
  exploration_sigma_end: 0.05
  exploration_anneal_fraction: 0.6
  actor_saturation_penalty: 0.0
  eval_every_decisions: 8000
  eval_envs: 8
  final_eval_envs: 32
  eval_seed: 10000
  checkpoint_every_decisions: 8000
  checkpoint_keep: 0
  checkpoint_replay: true
  device: cpu
  threads: 1
  evaluation_worker: true
  reference_cache: true
  seeds: 5
logger:
  wandb: false
  tensorboard: false
  project: uavvlc
  video: false
  wandb_mode: offline
control:
  motion: heuristic
  allocation: agents
design:
  waypoint: none
  waypoint_range: 25.0
  relative_features: false
  demonstrations: 0
  demonstration_noise: 0.3
  bc_weight: 0.0
  bc_alpha: null
  symmetric_sampling: false
  critic_layer_norm: false
  residual: none
  residual_scale: 0.3
  residual_base_margin: null
  residual_motion: command
  residual_target_range: 5.0
  residual_init: 0.01
  critic_burn_in: 0
  action_penalty: 0.0
  jump_start: false
  jump_start_stages: 5
  jump_start_tolerance: 0.05
seed: 0
experiment: algorithms
resume: null
progress: false
