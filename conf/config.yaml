# The run: python -m uavvlc.train [algo=modified|maddpg|dec_maddpg|ddpg] [train=quick|paper] [key=value ...]
defaults:
  - run_schema
  - _self_  # first: the groups below (and experiments, budgets) override these values
  - scenario: default
  - algo: modified
  - train: quick
  - logger: csv
  - budget: none

seed: 0
experiment: null  # set by conf/experiment/*.yaml; the report reads it
resume: null
progress: true

hydra:
  help:  # python -m uavvlc.train --help
    app_name: uavvlc.train
    header: |
      python -m uavvlc.train [group=option ...] [key=value ...]: one training run into Hydra's run
      folder (outputs/); -m for a sweep (-m algo=modified,masac seed=0,1,2). Examples:
        python -m uavvlc.train train=smoke algo=mappo          a try in seconds
        python -m uavvlc.train scenario=L1 train=standard      a ladder rung at the judged budget
        python -m uavvlc.train "logger=[csv,wandb,tensorboard]" dashboards
        python -m uavvlc.train -m +experiment=algorithms budget=standard   the paper's E3
      Every key, its default and its meaning: docs/keys.md (python -m uavvlc.learn.compose.keys).
    footer: |
      Guides: README.md, docs/usage.md (commands), docs/algorithms.md (the families), docs/keys.md (keys).
  run:
    # the seed and microseconds in the name: two runs started in the same second do not collide
    dir: outputs/${now:%Y-%m-%d}/${now:%H-%M-%S-%f}_${algo.name}_seed${seed}
  sweep:
    dir: multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}
    subdir: ${hydra.job.num}_${short_dirname:${hydra.job.override_dirname}}
  callbacks:
    sweep_check:  # every job of a sweep checked before the first starts (uavvlc/learn/run/sweep_check.py)
      _target_: uavvlc.learn.run.sweep_check.SweepCheck
    run_folder:  # the run folder checked and claimed before Hydra writes into it (uavvlc/learn/run/run_folder_check.py)
      _target_: uavvlc.learn.run.run_folder_check.RunFolderCheck
    failed_jobs:  # a sweep with a failed job exits with status 1 (uavvlc/learn/run/sweep_status.py)
      _target_: uavvlc.learn.run.sweep_status.FailedJobsExitStatus
