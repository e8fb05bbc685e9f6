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
    - algo=shac
    - budget=standard
    - progress=False
    - +experiment=algorithms
    - control.motion=heuristic
  job:
    name: train
    chdir: null
    override_dirname: +experiment=algorithms,algo=shac,budget=standard,control.motion=heuristic,progress=False
    id: train_0
    num: 0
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
    output_dir: /work/runs/PC_shac/motion_heuristic/0_+experiment=algorithms,algo=shac,budget=standard,control.motion=heuristic,progress=False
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
