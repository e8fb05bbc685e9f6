# The default: a few minutes on a 2-core laptop CPU, small networks, visible learning.
defaults:
  - train_schema
  - _self_
