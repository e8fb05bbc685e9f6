# The paper's modified MADDPG: local Q_f(o_f, a_f) on r_f plus twin global Q_G1, Q_G2(o, a) on r_G.
defaults:
  - /ddpg_schema@_here_
  - _self_
name: modified
critic: decentralized
twin_global_critic: true
policy_delay: 2
