# APG (Brax's analytic policy gradient): the actor through whole episodes of the differentiable env
# (window_frames null: the scenario's whole episode, scenario.frames_per_episode).
defaults:
  - /shac_schema@_here_
  - _self_
name: apg
window_frames: null
