# Learning ladder [D16], rung L3: L2 with Gauss-Markov users (the default mobility).
defaults:
  - L2
  - _self_

user_mobility: gauss_markov
