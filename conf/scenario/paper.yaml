# The paper's preset: a decision every slot (K = N = 100) and one 500-frame episode (SPEC 1).
defaults:
  - default
  - _self_

decisions_per_frame: 100
frames_per_episode: 500
