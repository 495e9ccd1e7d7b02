# Sweep jobs as a SLURM job array (pip install 'torchfrac[sweep]'): hydra/launcher=slurm.
# One job per sweep point with one GPU and cpus_per_task torch threads; hydra.sweep.dir must be on a
# file system the compute nodes share. Override any key: hydra.launcher.partition=gpu,
# hydra.launcher.timeout_min=600; for CPU-only nodes: hydra.launcher.gpus_per_node=null device=cpu.
defaults:
  - submitit_slurm

timeout_min: 240
nodes: 1
tasks_per_node: 1
gpus_per_node: 1
cpus_per_task: 8
mem_gb: 32
array_parallelism: 64
