# @package _global_
# E2: total rate against the minimum rate R_min, log-spaced from the default 0.1 kb/s up to 10 Mb/s,
# past where it binds (a served user's rate is a few Mb/s).
# python -m uavvlc.train -m +experiment=min_rate_sweep [budget=quick|paper] [hydra/launcher=joblib|submitit_local|slurm]
defaults:
  - override /budget: quick
  - override /hydra/launcher: joblib

experiment: min_rate_sweep
hydra:
  sweep:
    dir: multirun/min_rate_sweep/${now:%Y-%m-%d_%H-%M-%S}
  sweeper:
    params:
      scenario.min_user_rate: 100,1000,10000,100000,1000000,10000000
