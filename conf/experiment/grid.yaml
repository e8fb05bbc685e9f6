# @package _global_
# E5: rate against power over F x M x alpha x CoMP (the paper's comprehensive figure).
# python -m uavvlc.train -m +experiment=grid [budget=quick|paper] [hydra/launcher=joblib|submitit_local|slurm]
defaults:
  - override /budget: quick
  - override /hydra/launcher: joblib

experiment: grid
hydra:
  sweep:
    dir: multirun/grid/${now:%Y-%m-%d_%H-%M-%S}
  sweeper:
    params:
      scenario.num_uavs: 3,5
      scenario.num_users: 9,15
      scenario.alpha: 0.2,0.8
      scenario.comp: true,false
