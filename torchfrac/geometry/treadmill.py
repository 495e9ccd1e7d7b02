"""The treadmill (``geometry=treadmill``): the strip's window follows each member's crack tip.

Whenever a member's tip passes ``x_w = tip_window W`` by at least one cell, that member's fields
shift left by ``k = floor((x_tip - x_w)/dx)`` whole columns: the ``k`` leftmost columns (the far
wake) are dropped, and ``k`` columns of intact material enter at the right in the background state at
rest (phi = 1 times the material's quenched noise, u = (0, eps_yy y), p = 0). Members shift
independently. The left and right columns stay rollers (u_x = 0, u_y free): the new left column's
u_x and p_x are set to 0, which is the state of the relaxed far wake (each half of the broken strip
translated rigidly by its grip). The shift is a tensor operation between step blocks, so every step
path (eager, fused C++, compiled, Triton) runs unchanged inside a block.

Positions are reported in the material frame: ``x_material = x_window + window_offset``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from torchfrac.geometry.strip import Strip
from torchfrac.grid import Grid


@dataclass(frozen=True)
class Treadmill(Strip):
    """Edge crack in a strip whose window moves with the tip (kept near ``tip_window W``)."""

    tip_window: float = 0.5
    kind = "treadmill"
    moving_window = True

    def window_x(self, grid: Grid) -> float:
        """x (xi, window frame) where the tip is kept."""
        return self.tip_window * grid.W

    def shift_columns(self, grid: Grid, tip_x: np.ndarray) -> np.ndarray:
        """Columns each member shifts by (int64 ``[B]``, >= 0) for window-frame tips ``tip_x`` (NaN: none)."""
        over = (np.asarray(tip_x, dtype=np.float64) - self.window_x(grid)) / grid.dx
        over = np.where(np.isfinite(over), over, 0.0)
        return np.maximum(np.floor(over + 1e-9), 0.0).astype(np.int64)


def shift_fields(fields: dict[str, torch.Tensor], k: torch.Tensor, entering: dict[str, torch.Tensor]
                 ) -> dict[str, torch.Tensor]:
    """Shift node fields ``[B, C, ny, nx]`` left by ``k[b]`` columns per member, filling from ``entering``.

    ``entering[name]`` is a field of the same shape whose last ``k[b]`` columns are what enters member b
    (its other columns are not read). Pure: new tensors, inputs untouched.
    """
    out = {}
    for name, x in fields.items():
        B, C, ny, nx = x.shape
        i = torch.arange(nx, device=x.device).view(1, 1, 1, nx)
        src = i + k.view(B, 1, 1, 1).to(x.device)
        inside = src < nx
        idx = src.clamp(max=nx - 1).expand(B, C, ny, nx)
        out[name] = torch.where(inside, x.gather(-1, idx), entering[name])
    return out
