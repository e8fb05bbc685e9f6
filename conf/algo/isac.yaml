# ISAC: soft actor-critic with an independent Q_f(o_f, a_f) per UAV on r_f (TorchRL's SACLoss).
defaults:
  - /sac_schema@_here_
  - _self_
name: isac
centralised_critic: false
