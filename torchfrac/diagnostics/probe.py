"""What a run measures at each output interval: tips, energies and the J-integral's contour parts.

:func:`probe` reads a State and returns per-member tensors ``[B]`` (window frame, xi; energies in
e_c xi^2; contour parts as in :mod:`.jintegral`). It never changes the State.
"""

from __future__ import annotations

import torch

from torchfrac.diagnostics.energies import energies
from torchfrac.diagnostics.jintegral import contour_parts
from torchfrac.diagnostics.tip import tip_position
from torchfrac.model import Model
from torchfrac.state import State


def probe(model: Model, s: State, two_tips: bool, J_half_length: float, J_half_height: float
          ) -> dict[str, torch.Tensor]:
    """Tip(s) (window frame), energies and J-integral parts of every member."""
    g = model.grid
    y0 = -0.5 * g.H
    tx, ty = tip_position(s.phi, g.dx, y0)
    out = {"tip_x": tx, "tip_y": ty}
    if two_tips:
        lx, ly = tip_position(s.phi.flip(-1), g.dx, y0)
        out["left_tip_x"] = g.W - lx
        out["left_tip_y"] = ly
    out.update(energies(model, s))
    out.update(contour_parts(model, s, tx, ty, J_half_length, J_half_height))
    return out
