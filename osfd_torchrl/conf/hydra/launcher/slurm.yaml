# Slurm through submitit: python -m osfd_torchrl.train -m hydra/launcher=slurm seed=0,1,2 ...
defaults:
  - submitit_slurm
timeout_min: 240
cpus_per_task: 2
mem_gb: 8
nodes: 1
tasks_per_node: 1
array_parallelism: 64
# partition: <your partition>
