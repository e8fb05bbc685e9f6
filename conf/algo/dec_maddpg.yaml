# Decentralized MADDPG: Q_f(o_f, a_f) per UAV on r_f, nothing shared.
defaults:
  - /ddpg_schema@_here_
  - _self_
name: dec_maddpg
critic: decentralized
twin_global_critic: false
policy_delay: 1
