# Learning ladder [D16], rung L4: three UAVs over three static users, one user per UAV (J_K = 1):
# a matching, one user each.
defaults:
  - default
  - _self_

num_uavs: 3
num_users: 3
user_mobility: static
max_users_per_uav: 1
