# @package _global_
# The quick budget: 3 seeds and short runs on one core each, so that a whole experiment fits in
# about 30 minutes on a 2-core machine with hydra/launcher=joblib (two jobs at a time). Too small
# to judge effects of a few percent: the report says so through its intervals.
train:
  seeds: 3  # seeds 0 .. 2 of every variant in one job (train.seeds: one process)
  total_decisions: 8000
  eval_every_decisions: 1600  # 20 frames of 8 scenarios x 10 decisions
  checkpoint_every_decisions: 4000
progress: false
