# SPEC 8: the paper's hyperparameters and its 50,000 decisions (one scenario, one update per decision).
# It also selects the paper's scenario preset (a decision every slot, one 500-frame episode).
defaults:
  - /train_schema@_here_
  - override /scenario@_global_.scenario: paper
  - _self_
total_decisions: 50000
num_envs: 1
init_random_decisions: 1000
updates_per_decision: 1.0
batch_size: 64
buffer_size: 50000
actor_hidden: [1024, 512]
local_critic_hidden: [512, 256]
global_critic_hidden: [1024, 512, 256]
lr_actor: 1.0e-4
lr_critic: 1.0e-3
gamma: 0.99
tau: 0.0005
exploration_sigma_init: 0.5
exploration_sigma_end: 0.05
eval_every_decisions: 2500  # 25 frames of the paper's scenario (100 decisions a frame)
checkpoint_every_decisions: 5000
