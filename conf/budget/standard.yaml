# @package _global_
# The standard budget: train=standard (about 10 minutes per run on one thread, two runs side by
# side with hydra/launcher=joblib) and 5 seeds; the experiments that sweep many variants (E1
# alpha, E2 R_min, E5 grid) run 3, from conf/budget_seeds/standard_<experiment>.yaml, so each
# sweep part fits in about 2.5 hours on 2 cores. For sweeps: +experiment=<name> budget=standard
# (a single run takes train=standard instead).
defaults:
  - _self_
  - optional /budget_seeds@_global_: standard_${experiment}
  - override /train: standard
progress: false
train:
  seeds: 5  # seeds 0 .. 4 of every variant in one job (train.seeds: one process)
