"""Geometry and loading: the strip grid, its boundary conditions, the load, seed cracks, noise.

- :mod:`.loading`: Gamma_0, e_c/mu from ell_0/xi, eps_yy from G_0/Gamma_0;
- :mod:`.profile`: the 1D equilibrium crack profile of the seed cracks;
- :mod:`.noise`: quenched noise of phi, a function of the material node;
- :mod:`.strip`: grid, held DOF, stretched state, :class:`Strip` (edge crack, fixed strip);
- :mod:`.treadmill`: :class:`Treadmill` (the window follows the tip), the shift of its fields and the damping
  of its absorbing end layers (the callbacks of torchfrac.callbacks.treadmill call them);
- :mod:`.centered`: :class:`Centered` (centred crack with two tips, Fig. S3).

Torch and numpy only.
"""

from __future__ import annotations

from typing import Any

from torchfrac.errors import ConfigError
from torchfrac.geometry.centered import Centered
from torchfrac.geometry.loading import GAMMA0_OVER_ECXI, I_GAMMA, background_strain, ec_over_mu
from torchfrac.geometry.profile import crack_profile, profile_distance
from torchfrac.geometry.strip import Strip, free_mask, grid_from_lengths, seed_crack_phi, segment_phi, stretched_u
from torchfrac.geometry.treadmill import Treadmill, damp_layers, shift_fields, shift_window, sponge_layers

KINDS = ("strip", "treadmill", "centered")

__all__ = ["GAMMA0_OVER_ECXI", "I_GAMMA", "KINDS", "Centered", "Strip", "Treadmill", "background_strain",
           "crack_profile", "damp_layers", "ec_over_mu", "free_mask", "grid_from_lengths", "make_geometry",
           "profile_distance", "seed_crack_phi", "segment_phi", "shift_fields", "shift_window", "sponge_layers",
           "stretched_u"]


def make_geometry(g: Any) -> Strip | Treadmill | Centered:
    """The geometry object of a ``geometry`` config section (``kind`` strip | treadmill | centered)."""
    kind = g.kind
    if kind == "strip":
        return Strip(crack_tip=float(g.crack_tip), end_margin=float(g.end_margin))
    if kind == "treadmill":
        return Treadmill(crack_tip=float(g.crack_tip), end_margin=float(g.end_margin),
                         tip_window=float(g.tip_window),
                         sponge_width=None if g.sponge_width is None else float(g.sponge_width),
                         sponge_strength=float(g.sponge_strength))
    if kind == "centered":
        return Centered(seed_length=float(g.seed_length), end_margin=float(g.end_margin))
    raise ConfigError(f"geometry.kind={kind!r} is unknown; allowed: {', '.join(KINDS)}")
