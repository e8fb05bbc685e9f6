# MASAC: soft actor-critic with a centralised Q_f(o_1..F, a_1..F) per UAV on r_f (TorchRL's SACLoss).
defaults:
  - /sac_schema@_here_
  - _self_
name: masac
centralised_critic: true
