"""Per-member energies and finiteness of a State (read it, never change it), and the energy identity's error."""

from __future__ import annotations

import numpy as np
import torch

from torchfrac.model import Model, elastic_energy, kinetic_energy, surface_energy
from torchfrac.state import State


def energies(model: Model, s: State) -> dict[str, torch.Tensor]:
    """Per-member energies ``[B]`` in e_c xi^2: kinetic, elastic, surface, potential, dissipated, total."""
    T = kinetic_energy(model, s.p, s.phi)
    Ue = elastic_energy(model, s.u, s.phi)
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


def energy_balance(total, ramp_work, treadmill_energy) -> np.ndarray:
    """E = total_energy - ramp_work - treadmill_energy (e_c xi^2): conserved by the scheme up to its time error."""
    return np.asarray(total, dtype=np.float64) - np.asarray(ramp_work) - np.asarray(treadmill_energy)


def energy_error(E, E_ref) -> np.ndarray:
    """Relative error of the energy identity (E - E_ref) / |E_ref|, E from :func:`energy_balance` and E_ref its
    value at the first sample (broadcast against E); 0 where E_ref = 0 (an unloaded strip)."""
    ref = np.asarray(E_ref, dtype=np.float64)
    return (np.asarray(E, dtype=np.float64) - ref) / np.where(ref != 0.0, np.abs(ref), np.inf)
