# @package _global_
# E6: constant acceleration against constant velocity at alpha = 0.8 (paper: about +8%).
# python -m uavvlc.train -m +experiment=motion [budget=quick|paper] [hydra/launcher=joblib|submitit_local|slurm]
defaults:
  - override /budget: quick
  - override /hydra/launcher: joblib

experiment: motion
scenario:
  alpha: 0.8
hydra:
  sweep:
    dir: multirun/motion/${now:%Y-%m-%d_%H-%M-%S}
  sweeper:
    params:
      scenario.motion: constant_acceleration,constant_velocity,constant_velocity_bounded
