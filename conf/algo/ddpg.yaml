# DDPG: one agent pi(o_1..F) -> a_1..F with one Q(o, a) on the team reward sum_f r_f.
defaults:
  - /ddpg_schema@_here_
  - _self_
name: ddpg
critic: joint
twin_global_critic: false
policy_delay: 1
