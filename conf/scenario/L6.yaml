# Learning ladder [D16], rung L6: the default scenario (L5 with Gauss-Markov users).
defaults:
  - L5
  - _self_

user_mobility: gauss_markov
