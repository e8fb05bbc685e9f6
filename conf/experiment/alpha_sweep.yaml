# @package _global_
# E1: reward, total rate and power convergence over alpha (the paper's reward, totalrate and power-3 figures).
# python -m uavvlc.train -m +experiment=alpha_sweep [budget=quick|paper] [hydra/launcher=joblib|submitit_local|slurm]
defaults:
  - override /budget: quick
  - override /hydra/launcher: joblib

experiment: alpha_sweep
hydra:
  sweep:
    dir: multirun/alpha_sweep/${now:%Y-%m-%d_%H-%M-%S}
  sweeper:
    params:
      scenario.alpha: 0.0,0.2,0.4,0.6,0.8,1.0
