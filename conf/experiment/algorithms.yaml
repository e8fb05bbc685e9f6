# @package _global_
# E3: modified MADDPG against MADDPG, decentralized MADDPG and DDPG (the paper's baseline figure), and
# beside them TorchRL's SAC (masac, isac) and PPO (mappo, ippo) families and the analytic-gradient
# learner through the differentiable env (shac, SPEC 8c; its defaults: issue 39 found no better preset).
# python -m uavvlc.train -m +experiment=algorithms [budget=quick|paper] [hydra/launcher=joblib|submitit_local|slurm]
defaults:
  - override /budget: quick
  - override /hydra/launcher: joblib

experiment: algorithms
hydra:
  sweep:
    dir: multirun/algorithms/${now:%Y-%m-%d_%H-%M-%S}
  sweeper:
    params:
      algo: modified,modified_team,maddpg,dec_maddpg,ddpg,masac,isac,mappo,ippo,shac
