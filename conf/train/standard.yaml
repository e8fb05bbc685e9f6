# The budget at which experiments are judged on this machine: at most about 10 minutes per run on
# one thread (two runs side by side on 2 cores). Every hyperparameter is written out; the learning
# ones are the best trial of the search in docs/results/tuning/ (train=quick's too).
defaults:
  - /train_schema@_here_
  - _self_
total_decisions: 120000
num_envs: 8
init_random_decisions: 800
updates_per_decision: 0.25
batch_size: 64
buffer_size: 50000
actor_hidden: [64, 64]
local_critic_hidden: [64, 64]
global_critic_hidden: [128, 64]
lr_actor: 9.0e-5
lr_critic: 3.4e-4
gamma: 0.99
tau: 0.0055
exploration_sigma_init: 0.32
exploration_sigma_end: 0.05
exploration_anneal_fraction: 0.6
actor_saturation_penalty: 0.0
eval_every_decisions: 8000  # 100 frames of the default scenario's 8 x 10 decisions
eval_envs: 8
final_eval_envs: 32
eval_seed: 10000
checkpoint_every_decisions: 8000
device: cpu
threads: 1
