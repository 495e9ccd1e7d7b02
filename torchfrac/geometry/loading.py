"""Loading of a strip: the fracture energy Gamma_0, e_c/mu from ell_0/xi, and the background strain from G_0/Gamma_0.

- ``Gamma_0 = 4 I e_c xi`` with ``I = int_0^1 sqrt(1 - g(phi)) dphi = 0.716575`` (the energy of the 1D
  equilibrium crack profile), so ``ell_0/xi = Gamma_0/(mu xi) = 4 I e_c/mu``.
- ``G_0 = mu W(eps_yy) H``: the elastic energy per unit length of the stretched intact strip,
  ``F = diag(1, 1 + eps_yy)``; hence ``W(eps_yy) = (G_0/Gamma_0) (ell_0/xi) / (H/xi)``.
"""

from __future__ import annotations

from torchfrac.derived import GAMMA0_OVER_ECXI, I_GAMMA
from torchfrac.materials import uniaxial_energy

__all__ = ["GAMMA0_OVER_ECXI", "I_GAMMA", "background_strain", "ec_over_mu"]


def ec_over_mu(ell0_over_xi: float) -> float:
    """e_c/mu from ell_0/xi = Gamma_0/(mu xi) = 4 I e_c/mu."""
    return ell0_over_xi / GAMMA0_OVER_ECXI


def background_strain(G0_over_Gamma0: float, ell0_over_xi: float, H: float, elasticity: str = "neo_hookean",
                      j_min: float = 0.2) -> float:
    """eps_yy of the intact strip storing ``G_0 = mu W(eps_yy) H`` per unit length."""
    target = G0_over_Gamma0 * ell0_over_xi / H
    lo, hi = 0.0, 1.0
    while uniaxial_energy(hi, elasticity, j_min) < target:
        hi *= 2.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if uniaxial_energy(mid, elasticity, j_min) < target:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)
