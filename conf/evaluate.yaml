# Evaluate a policy on held-out scenarios:
#   python -m uavvlc.evaluate policy=heuristic|ceiling|random|checkpoint:PATH [scenario.key=value ...]
#   [control.motion=heuristic|control.allocation=heuristic: policy=random draws only the other part]
# With policy=checkpoint:PATH the scenario is the checkpoint's, unless overridden here.
defaults:
  - evaluate_schema
  - scenario: default
  - _self_

policy: heuristic
seed: 10000  # held-out scenarios (train.eval_seed's default, far from the training seeds)
envs: 32  # held-out scenarios, one whole episode each (train.final_eval_envs's default)
device: cpu
output_dir: null  # null: Hydra's run folder below
bound: false  # true: the placement bound too (SPEC 8c; a few minutes for 32 scenarios at the search below)
bound_candidates: 96  # hover placements per scenario and round of the search
bound_rounds: 8

hydra:
  help:  # python -m uavvlc.evaluate --help
    app_name: uavvlc.evaluate
    header: |
      python -m uavvlc.evaluate policy=heuristic|ceiling|random|'checkpoint:PATH' [key=value ...]:
      whole-episode evaluation [D14] on held-out scenarios; bound=true adds the placement bound.
      Of the groups below only scenario= applies (scenario=L1); its keys: docs/keys.md.
    footer: |
      Guides: docs/usage.md ("Evaluation", "The placement bound"), docs/keys.md (the scenario's keys).
  run:
    dir: outputs/evaluate/${now:%Y-%m-%d}/${now:%H-%M-%S-%f}
  sweep:
    dir: multirun/evaluate/${now:%Y-%m-%d}/${now:%H-%M-%S}
    subdir: ${hydra.job.num}_${short_dirname:${hydra.job.override_dirname}}
  callbacks:
    run_folder:  # the run folder checked and claimed before Hydra writes into it (uavvlc/learn/run/run_folder_check.py)
      _target_: uavvlc.learn.run.run_folder_check.RunFolderCheck
