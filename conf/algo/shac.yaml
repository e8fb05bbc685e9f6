# SHAC (Xu et al. 2022): the actor through windows of 10 frames of the differentiable env, a value
# critic on TD(lambda) targets for each window's tail (uavvlc/learn/algorithms/shac.py, SPEC 8c).
defaults:
  - /shac_schema@_here_
  - _self_
name: shac
