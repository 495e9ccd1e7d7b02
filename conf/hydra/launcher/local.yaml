# Parallel sweep jobs on this machine (pip install 'torchfrac[sweep]'): hydra/launcher=local.
# Each job is a process of its own with cores / n_jobs torch threads (solver.threads overrides it);
# on a machine with several GPUs job k runs on GPU k mod count: set n_jobs to the number of GPUs.
defaults:
  - joblib

n_jobs: 2
