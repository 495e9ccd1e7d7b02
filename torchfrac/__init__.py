"""torchfrac: batched phase-field simulations of dynamic brittle fracture on PyTorch.

The Chen-Bouchbinder-Karma model (Nature Physics 2017) in dimensionless form:
lengths in xi, times in tau, energies in e_c xi^2.

Importing torchfrac sets ``THP_MEM_ALLOC_ENABLE=1`` unless it is already set:
PyTorch's CPU allocator then asks for transparent huge pages for buffers of
2 MB and more. A large batch allocates every stage output afresh each step,
and with 4 kB pages the page faults doubled the per-member cost of a 16-member
512^2 batch (docs/performance.md). PyTorch reads the variable at its first CPU
allocation, so it only takes effect when torchfrac is imported before any
tensor is made; set it to 0 beforehand to opt out.

``Simulation``, ``simulate`` and ``compose`` are imported on first use, so
the solver core (``torchfrac.kernels.fast``, ``torchfrac.stepper``, ...) imports with
torch and numpy alone: no Hydra, xarray or netCDF4 (a GPU machine's image
may lack them; scripts/benchmarks/bench.py and scripts/benchmarks/gpu_check.sh need only torch).
"""

import importlib
import os

os.environ.setdefault("THP_MEM_ALLOC_ENABLE", "1")

__all__ = ["ConfigError", "Simulation", "__version__", "compose", "simulate"]
__version__ = "0.1.0"
_LAZY = {"Simulation": "torchfrac.simulation", "simulate": "torchfrac.simulation", "compose": "torchfrac.config",
         "ConfigError": "torchfrac.errors"}


def __getattr__(name: str):
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'torchfrac' has no attribute {name!r}")
