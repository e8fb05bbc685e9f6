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
  run:
    # the seed and microseconds in the name: two runs started in the same second do not collide
    dir: outputs/${now:%Y-%m-%d}/${now:%H-%M-%S-%f}_${algo.name}_seed${seed}
  sweep:
    dir: multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}
    subdir: ${hydra.job.num}_${short_dirname:${hydra.job.override_dirname}}
  callbacks:
    run_folder:  # the run folder checked and claimed before Hydra writes into it (uavvlc/learn/run/run_folder_check.py)
      _target_: uavvlc.learn.run.run_folder_check.RunFolderCheck
    failed_jobs:  # a sweep with a failed job exits with status 1 (uavvlc/learn/run/sweep_status.py)
      _target_: uavvlc.learn.run.sweep_status.FailedJobsExitStatus
