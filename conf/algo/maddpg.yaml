# MADDPG: a centralized Q_f(o_1..F, a_1..F) per UAV on r_f.
defaults:
  - /ddpg_schema@_here_
  - _self_
name: maddpg
critic: centralized
twin_global_critic: false
policy_delay: 1
