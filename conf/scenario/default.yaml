# The SPEC defaults: every value is defined once, in uavvlc.config.ScenarioConfig (one commented
# field each; docs/model.md says how each is read). Override any on the command line
# (scenario.alpha=0.5) or in a preset beside this file (paper.yaml).
defaults:
  - /scenario_schema@_here_
  - _self_
