# MATD3: TD3 with a centralised Q_f(o_1..F, a_1..F) per UAV on r_f (TorchRL's TD3Loss).
defaults:
  - /td3_schema@_here_
  - _self_
name: matd3
centralised_critic: true
