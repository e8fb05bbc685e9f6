# Learning ladder [D16], rung L1: one UAV over one static user, one user per UAV (J_K = 1).
# Each rung is one change from the one before; L6 is the default scenario.
#   python -m uavvlc.ladder rungs=L1,L2 seeds=3      (or python -m uavvlc.train scenario=L1)
defaults:
  - default
  - _self_

num_uavs: 1
num_users: 1
user_mobility: static
max_users_per_uav: 1
