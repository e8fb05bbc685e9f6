# @package _global_
# A try in seconds (not a result): 400 decisions (10 frames of 4 scenarios), 10-frame episodes, 2 held-out scenarios;
#   python -m uavvlc.train train=smoke [algo=...]; every family runs with it (tests/test_train.py).
# It shortens the scenario's episode too (scenario.frames_per_episode), hence the global package.
defaults:
  - /train_schema@train
  - _self_
train:
  total_decisions: 400
  num_envs: 4
  init_random_decisions: 80
  eval_every_decisions: 200
  eval_envs: 2
  final_eval_envs: 2
  checkpoint_every_decisions: 200
scenario:
  frames_per_episode: 10
