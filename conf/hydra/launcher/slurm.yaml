# A SLURM cluster through submitit: python -m uavvlc.train -m +experiment=... hydra/launcher=slurm
# Set partition (and account, qos, ...) for your cluster on the command line or here, e.g.
#   hydra.launcher.partition=cpu hydra.launcher.timeout_min=240
defaults:
  - submitit_slurm

cpus_per_task: 2
mem_gb: 8
timeout_min: 180
nodes: 1
tasks_per_node: 1
array_parallelism: 64
