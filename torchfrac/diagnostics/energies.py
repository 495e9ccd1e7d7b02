"""Per-member energies and finiteness of a State (read it, never change it), and the energy identity's error."""

from __future__ import annotations

import torch

from torchfrac.derived import energy_balance, energy_error
from torchfrac.kernels import cell_energy
from torchfrac.model import Model, elastic_energy, kinetic_energy, surface_energy
from torchfrac.state import State

__all__ = ["energies", "energy_balance", "energy_error", "finite_members"]


def energies(model: Model, s: State) -> dict[str, torch.Tensor]:
    """Per-member energies ``[B]`` in e_c xi^2: kinetic, elastic, surface, potential, dissipated, total."""
    T = kinetic_energy(model, s.p, s.phi)
    Ue = elastic_energy(model, s.u, s.phi, cell_energy(model, s.u))
    Us = surface_energy(model, s.phi)
    return {
        "kinetic_energy": T,
        "elastic_energy": Ue,
        "surface_energy": Us,
        "potential_energy": Ue + Us,
        "dissipated_energy": s.dissipated,
        "total_energy": T + Ue + Us + s.dissipated,
    }


def finite_members(s: State) -> torch.Tensor:
    """``[B]`` bool: True where every field of the member is finite."""
    ok = torch.isfinite(s.u).flatten(1).all(dim=1)
    ok &= torch.isfinite(s.p).flatten(1).all(dim=1)
    ok &= torch.isfinite(s.phi).flatten(1).all(dim=1)
    return ok

