# APG (Brax's analytic policy gradient): the actor through whole episodes of the differentiable env
# (window_frames = the default scenario's T; set it to scenario.frames_per_episode for another T).
defaults:
  - shac_schema
  - _self_
name: apg
window_frames: 100
