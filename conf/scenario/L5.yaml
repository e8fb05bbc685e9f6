# Learning ladder [D16], rung L5: L4 with nine static users, up to three per UAV (J_K = 3).
defaults:
  - L4
  - _self_

num_users: 9
max_users_per_uav: 3
