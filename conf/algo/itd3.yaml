# ITD3: TD3 with a per-UAV Q_f(o_f, a_f) on r_f (TorchRL's TD3Loss).
defaults:
  - /td3_schema@_here_
  - _self_
name: itd3
centralised_critic: false
