# The learning ladder [D16]: python -m uavvlc.ladder [rungs=L1,L2] [seeds=3] [any training override ...]
# Its own keys are these; every other key=value goes to the training sweep (conf/config.yaml's).
rungs: [L1, L2, L3, L4, L5, L6]  # presets conf/scenario/L*.yaml
seeds: 3  # seeds first_seed, first_seed + 1, ... per rung
first_seed: 0
# the heuristic's coverage margins (m) scanned per rung; its bar on a rung is the best of them
heuristic_margins: [0.0, 1.0, 2.0, 5.0, 10.0, 15.0]
sound_closure: 0.9  # a learner is sound on a rung when every seed closes this share of ceiling-to-heuristic
# a closure whose gap (heuristic - ceiling, or - random) is below this (reward units) is undefined:
# there is nothing to close, and a tiny gap would turn noise into any closure
min_gap: 0.01
cache_dir: outputs/ladder_cache  # the margin scans, computed once per rung and evaluation setting
report: null  # a ladder sweep folder: rewrite its tables from what is there (no training)
