# @package _global_
# E4: CoMP against non-CoMP at F = 5 UAVs, M = 15 users (paper: +12% reward with CoMP).
# python -m uavvlc.train -m +experiment=comp [budget=quick|paper] [hydra/launcher=joblib|submitit_local|slurm]
defaults:
  - override /budget: quick
  - override /hydra/launcher: joblib

experiment: comp
scenario:
  num_uavs: 5
  num_users: 15
hydra:
  sweep:
    dir: multirun/comp/${now:%Y-%m-%d_%H-%M-%S}
  sweeper:
    params:
      scenario.comp: true,false
