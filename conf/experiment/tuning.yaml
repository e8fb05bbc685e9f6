# @package _global_
# The hyperparameter search of docs/results/tuning/: Hydra's Optuna sweeper (TPE) maximizes the
# steady-state whole-episode evaluation reward ([D14], what `python -m uavvlc.train` returns) of
# `modified` on the default scenario, scored on its mean over the seeds 0 .. train.seeds - 1 of each
# trial (trained in one process, uavvlc/learn/seeds/batch.py), two trials at a time on one thread each.
# python -m uavvlc.train -m +experiment=tuning [hydra.sweeper.n_trials=N]
# The study lives in memory (hydra-optuna-sweeper pins optuna 2.10, whose sqlite storage did not
# work in this environment): every trial's numbers are in its run folder.
defaults:
  - override /hydra/sweeper: optuna
  - override /hydra/sweeper/sampler: tpe
  - override /hydra/launcher: joblib

experiment: tuning
progress: false
train:
  seeds: 3
  total_decisions: 60000
  eval_every_decisions: 4000  # 50 frames of 8 scenarios x 10 decisions
hydra:
  sweep:
    dir: multirun/tuning/${now:%Y-%m-%d_%H-%M-%S}
  launcher:
    n_jobs: 2
  sweeper:
    direction: maximize
    study_name: uavvlc_tuning
    n_trials: 24
    n_jobs: 2
    max_failure_rate: 0.5
    sampler:
      seed: 0
      n_startup_trials: 8
    params:
      train.gamma: choice(0.99, 0.995, 0.999)
      train.lr_actor: tag(log, interval(3e-5, 1e-3))
      train.lr_critic: tag(log, interval(1e-4, 3e-3))
      train.tau: tag(log, interval(1e-3, 2e-2))
      train.exploration_sigma_init: interval(0.1, 0.6)
      train.batch_size: choice(64, 128, 256)
      train.updates_per_decision: choice(0.125, 0.25, 0.5)
      scenario.global_reward: choice(interference, team)
