# @package _global_
# 3 seeds under budget=standard for this many-variant experiment (see conf/budget/standard.yaml).
train:
  seeds: 3
