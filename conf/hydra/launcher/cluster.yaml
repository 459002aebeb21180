# A Slurm cluster through submitit: python train.py -m seed=0,1,2,3,4 hydra/launcher=cluster
# Adjust partition, time and resources to your cluster (hydra.launcher.partition=...).
defaults:
  - submitit_slurm

timeout_min: 720
cpus_per_task: 2
gpus_per_node: 0
mem_gb: 16
nodes: 1
tasks_per_node: 1
partition: null
array_parallelism: 32
