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
    dir: outputs/${now:%Y-%m-%d}/${now:%H-%M-%S}_${algo.name}
  sweep:
    dir: multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}
    subdir: ${hydra.job.num}_${short_dirname:${hydra.job.override_dirname}}
