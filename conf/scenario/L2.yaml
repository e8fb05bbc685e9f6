# Learning ladder [D16], rung L2: L1 with three static users, up to three per UAV (J_K = 3).
defaults:
  - L1
  - _self_

num_users: 3
max_users_per_uav: 3
