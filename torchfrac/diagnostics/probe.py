"""What a run measures at each output interval: tips, branches, energies and the J-integral's contour parts.

:func:`probe` reads a State and returns per-member tensors ``[B]`` (window frame, xi; energies in
e_c xi^2; contour parts as in :mod:`.jintegral`). It never changes the State.

Tips: ``lead_x``, ``lead_y`` are the most advanced point of the whole phi = 1/2 contour (every branch),
``tip_x``, ``tip_y`` the tracked tip: the same unless ``band`` restricts it to one branch after a split.
``branches`` and ``fork_y`` (:mod:`.branches`) are measured behind the lead.
"""

from __future__ import annotations

import torch

from torchfrac.diagnostics.branches import branch_count
from torchfrac.diagnostics.energies import energies
from torchfrac.diagnostics.jintegral import contour_parts
from torchfrac.diagnostics.tip import tip_position
from torchfrac.model import Model
from torchfrac.state import State


def probe(model: Model, s: State, two_tips: bool, J_half_length: float, J_half_height: float,
          branch_near: float, branch_far: float, band: tuple[torch.Tensor, torch.Tensor] | None = None
          ) -> dict[str, torch.Tensor]:
    """Tip(s) (window frame), branches, energies and J-integral parts of every member; ``band``: per-member
    ``(y_lo, y_hi)`` of the branch the tracked tip follows (None: no member has split)."""
    g = model.grid
    y0 = -0.5 * g.H
    lx, ly = tip_position(s.phi, g.dx, y0)
    tx, ty = (lx, ly) if band is None else tip_position(s.phi, g.dx, y0, band=band)
    n, fork_y = branch_count(s.phi, g.dx, y0, lx, branch_near, branch_far)
    out = {"tip_x": tx, "tip_y": ty, "lead_x": lx, "lead_y": ly, "branches": n, "fork_y": fork_y}
    if two_tips:
        lx, ly = tip_position(s.phi.flip(-1), g.dx, y0)
        out["left_tip_x"] = g.W - lx
        out["left_tip_y"] = ly
    out.update(energies(model, s))
    out.update(contour_parts(model, s, tx, ty, J_half_length, J_half_height))
    return out
