# @package _global_
# The learning ladder [D16], launched by python -m uavvlc.ladder (which adds scenario=L1,..., seed=
# and train.seeds=: one job per rung, its seeds in one process, or seed=a,b,... for a design a batched
# run does not do; then writes ladder.md / ladder.csv
# into the sweep folder). Jobs on one thread each, as many at a time as joblib sees cores;
# hydra/launcher=slurm on a cluster.
defaults:
  - override /hydra/launcher: joblib

experiment: ladder
progress: false
hydra:
  sweep:
    dir: multirun/ladder/${now:%Y-%m-%d_%H-%M-%S}
