# IPPO: PPO with an independent state-value critic V_f(o_f) per UAV on r_f (TorchRL's ClipPPOLoss, GAE).
defaults:
  - /ppo_schema@_here_
  - _self_
name: ippo
centralised_critic: false
