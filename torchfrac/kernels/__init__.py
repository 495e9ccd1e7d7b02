"""Fast evaluations of one step of the scheme (all agree with :func:`torchfrac.stepper.step_fn` to round-off).

- :mod:`torchfrac.kernels.fast`: ``make_advance`` (the switch between paths: ``solver.compile``,
  ``solver.cpu_kernel``, ``solver.cuda_kernel``);
- :mod:`torchfrac.kernels.registry`: the step backends it picks from (``eager``, ``inductor``, ``fused``,
  ``triton``, ``triton-fused``), each with its devices, ``available(model, device)`` and ``make(model, dt)``;
- :mod:`torchfrac.kernels.staged`: the staged step torch.compile compiles, and CPU member groups;
- :mod:`torchfrac.kernels.loops`: ``advance(state, n)`` from a step: a loop, or CUDA-graph replay;
- :mod:`torchfrac.kernels.cpu_kernel`: the fused C++ step (``csrc/fused_step.cpp``) and the relaxation's C++
  kernels;
- :mod:`torchfrac.kernels.build`: building the C++ library once per machine, and loading it;
- :mod:`torchfrac.kernels.triton_kernel`: the fused Triton step for CUDA (EXPERIMENTAL);
- :mod:`torchfrac.kernels.abi`: the C ABI both fused kernels are checked against;
- :func:`cell_energy`: the cell-mean strain energy <W>_c the diagnostics, snapshots and the relaxation's phase
  flow read, in one C++ pass where the library builds.

The kernels depend on the model (torchfrac.model), never the other way round: the model's functions are the
torch formulas every fast path is checked against.

Torch (and Triton for the CUDA kernel) only: no Hydra, xarray or I/O beyond the kernel cache.
"""

from __future__ import annotations

import torch

from torchfrac.model import Model, strain_energy


def cell_energy(model: Model, u: torch.Tensor) -> torch.Tensor:
    """Cell-mean strain energy ``<W>_c`` ``[B, 1, ny-1, nx-1]`` (mu) of u: CPU float fields in one pass of the C++
    kernel where it is built (:func:`torchfrac.kernels.cpu_kernel.elastic`, the same formulas, equal to
    round-off), else :func:`torchfrac.model.strain_energy` without the stress."""
    if u.device.type == "cpu" and not torch.compiler.is_compiling():
        from torchfrac.kernels import cpu_kernel

        if cpu_kernel.elastic_law(model.elasticity, u):
            _, Wc = cpu_kernel.elastic(u, None, None, model.grid.dx, model.grid.dx, model.elasticity, model.j_min,
                                       model.j_guard, need_force=False, need_energy=True)
            return Wc
    return strain_energy(model, u, need_stress=False)[0]
