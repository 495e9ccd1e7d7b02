# torch.compile of the step (torchfrac/fast.py): auto (compiled on CUDA and on large CPU batches,
# eager otherwise), true (compiled; an error where torch.compile has no backend), false (eager step_fn)
compile: auto
