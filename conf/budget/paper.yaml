# @package _global_
# The paper budget: SPEC 8 (train=paper: paper network sizes, 50,000 decisions, K = N) and 5 seeds.
defaults:
  - override /train: paper
progress: false
hydra:
  sweeper:
    params:
      seed: 0,1,2,3,4
