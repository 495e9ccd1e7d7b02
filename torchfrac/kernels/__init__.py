"""Fast evaluations of one step of the scheme (all agree with :func:`torchfrac.stepper.step_fn` to round-off).

- :mod:`torchfrac.kernels.fast`: ``make_advance`` (the switch between paths), the staged step
  torch.compile compiles, the CUDA-graph loop and CPU member groups;
- :mod:`torchfrac.kernels.cpu_kernel`: the fused C++ step (``csrc/fused_step.cpp``), built once per machine;
- :mod:`torchfrac.kernels.triton_kernel`: the fused Triton step for CUDA.

Torch (and Triton for the CUDA kernel) only: no Hydra, xarray or I/O beyond the kernel cache.
"""
