# @package _global_
# The paper budget: SPEC 8 (train=paper: paper network sizes, 50,000 decisions, K = N) and 5 seeds.
defaults:
  - override /train: paper
progress: false
train:
  seeds: 5  # seeds 0 .. 4 of every variant in one job (train.seeds: one process)
