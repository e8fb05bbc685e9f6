# A SLURM cluster through submitit: python -m uavvlc.train -m +experiment=... hydra/launcher=slurm
# Set partition (and account, qos, ...) for your cluster on the command line or here, e.g.
#   hydra.launcher.partition=cpu hydra.launcher.timeout_min=240
# submitit polls `sacct` for job states; where SLURM keeps no accounting (a small or test cluster)
# each poll fails and submitit falls back to squeue, harmlessly: its "Bypassing sacct error"
# warnings are silenced by uavvlc.train (SUBMITIT_LOG_LEVEL=ERROR unless set); sacct's own line
# "Slurm accounting storage is disabled" may still show.
defaults:
  - submitit_slurm

cpus_per_task: 2
mem_gb: 8
timeout_min: 180
nodes: 1
tasks_per_node: 1
array_parallelism: 64
signal_delay_s: 30  # submitit's USR2 this long before the time limit; SLURM's SIGTERM then checkpoints the run
