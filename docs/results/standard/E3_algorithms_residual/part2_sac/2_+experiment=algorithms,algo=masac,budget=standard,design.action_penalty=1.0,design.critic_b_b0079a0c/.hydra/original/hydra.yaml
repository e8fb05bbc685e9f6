hydra:
  run:
    dir: outputs/${now:%Y-%m-%d}/${now:%H-%M-%S-%f}_${algo.name}_seed${seed}
  sweep:
    dir: /tmp/out29c/E3res_sac
    subdir: ${hydra.job.num}_${short_dirname:${hydra.job.override_dirname}}
  launcher:
    _target_: hydra_plugins.hydra_joblib_launcher.joblib_launcher.JoblibLauncher
    n_jobs: 4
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
      algo: modified,modified_team,maddpg,dec_maddpg,ddpg,masac,isac,mappo,ippo
  help:
    app_name: ${hydra.job.name}
    header: '${hydra.help.app_name} is powered by Hydra.

      '
    footer: 'Powered by Hydra (https://hydra.cc)

      Use --hydra-help to view Hydra specific help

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
    run_folder:
      _target_: uavvlc.learn.run.run_folder_check.RunFolderCheck
    failed_jobs:
      _target_: uavvlc.learn.run.sweep_status.FailedJobsExitStatus
  output_subdir: .hydra
  overrides:
    hydra:
    - hydra.launcher.n_jobs=4
    - hydra.sweep.dir=/tmp/out29c/E3res_sac
    - hydra.mode=MULTIRUN
    task:
    - algo=masac
    - +experiment=algorithms
    - budget=standard
    - design.residual=heuristic
    - design.critic_burn_in=3000
    - design.action_penalty=1.0
    - seed=2
    - train.seeds=1
  job:
    name: train
    chdir: null
    override_dirname: +experiment=algorithms,algo=masac,budget=standard,design.action_penalty=1.0,design.critic_burn_in=3000,design.residual=heuristic,seed=2,train.seeds=1
    id: train_2
    num: 2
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
    cwd: /tmp/run29b
    config_sources:
    - path: hydra.conf
      schema: pkg
      provider: hydra
    - path: /tmp/run29b/conf
      schema: file
      provider: main
    - path: ''
      schema: structured
      provider: schema
    output_dir: /tmp/out29c/E3res_sac/2_+experiment=algorithms,algo=masac,budget=standard,design.action_penalty=1.0,design.critic_b_b0079a0c
    choices:
      experiment: algorithms
      budget: standard
      budget_seeds@_global_: standard_algorithms
      logger: csv
      train: standard
      algo: masac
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
