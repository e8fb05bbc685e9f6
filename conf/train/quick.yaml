# The default (the README's main job): a few minutes on a 2-core laptop CPU, small networks. Its
# values are the TrainConfig defaults (uavvlc/learn/config.py), defined there once.
defaults:
  - /train_schema@_here_
  - _self_
