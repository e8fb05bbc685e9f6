# @package _global_
# 3 seeds under budget=standard for this many-variant experiment (see conf/budget/standard.yaml).
hydra:
  sweeper:
    params:
      seed: 0,1,2
