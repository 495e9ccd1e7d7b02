"""torchfrac: batched phase-field simulations of dynamic brittle fracture on PyTorch.

The Chen-Bouchbinder-Karma model (Nature Physics 2017) in dimensionless form:
lengths in xi, times in tau, energies in e_c xi^2.
"""

from torchfrac.config import compose
from torchfrac.simulation import Simulation, simulate

__all__ = ["Simulation", "__version__", "compose", "simulate"]
__version__ = "0.1.0"
