# MAPPO: PPO with a centralised state-value critic V_f(o_1..F) per UAV on r_f (TorchRL's ClipPPOLoss, GAE).
defaults:
  - /ppo_schema@_here_
  - _self_
name: mappo
centralised_critic: true
