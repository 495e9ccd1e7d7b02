"""The treadmill (``geometry=treadmill``): the strip's window follows each member's crack tip.

Whenever a member's tip passes ``x_w = tip_window W`` by at least one cell, that member's fields
shift left by ``k = floor((x_tip - x_w)/dx)`` whole columns: the ``k`` leftmost columns (the far
wake) are dropped, and ``k`` columns of intact material enter at the right in the background state at
rest (phi = 1 times the material's quenched noise, u = (0, eps_yy y), p = 0). Members shift
independently. The material's velocity moves with it (a node that becomes the left edge keeps its
velocity while half of its lumped mass leaves with the dropped cells). The right column is a grip
at the background state (u_x = 0 and u_y = eps_yy y held), so the columns that enter continue it
without a kink. (As a roller with u_y free, the columns next to it drifted away from the background
while the crack's field reached them, every shift then put a strained junction next to the fresh
columns, and at H = 20 xi, eps_yy = 25 % the energy it brought in grew exponentially: the kinetic
energy went from 5 to 3000 e_c xi^2 in 20 tau, the same at dt/2.) Left edge in the wake: a roller at the wake's own lateral position,
u_x held at the value the column has when it becomes the edge (p_x = 0), u_y free. In the relaxed far
wake (each half of the broken strip translated rigidly by its grip) that value is 0; holding it
rather than resetting it to 0 keeps the shift from straining the new edge cells (zeroing it added
1 % of the entering energy per shift 20 xi behind the tip in a 10 xi strip). The shift is a
tensor operation between step blocks, so every step path (eager, fused C++, compiled, Triton) runs
unchanged inside a block.

Open ends. The window's left and right columns are artificial ends of an infinite strip, and with
reflecting rollers alone a treadmill pumps energy into the waves trapped between them: the right
end advances into the material at the crack speed (~0.95 c_s), so each reflection there gains energy
like a mirror moving into the wave (measured: H = 10.3 xi, W = 2 H, G0/Gamma0 = 1.3, the kinetic
energy followed a plain strip's for 200 tau, then grew from 17 to 56 e_c xi^2 in 60 tau and the run
broke down). So both ends carry absorbing layers (sponges) of width ``sponge_width`` (default W/10)
that damp the momentum toward rest, ``p -> p exp(-gamma(x) dt_block)`` between step blocks, with
``gamma = sponge_strength c_s / sponge_width (1 - distance/sponge_width)^2`` (strength 10: a shear wave
crossing the layer twice loses e^-6.7 of its amplitude; the quadratic ramp keeps the layer's own
reflection small). The background (at rest) is untouched. The absorbed kinetic energy and the energy
the shifts bring in and drop are ``treadmill_energy``.

Positions are reported in the material frame: ``x_material = x_window + window_offset``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from torchfrac.geometry.strip import Strip
from torchfrac.grid import Grid

SPONGE_HALO = 4
"""Columns a sponge block's slice extends beyond the damped columns (:meth:`Treadmill.sponge_blocks`)."""


@dataclass(frozen=True)
class Treadmill(Strip):
    """Edge crack in a strip whose window moves with the tip (kept near ``tip_window W``)."""

    tip_window: float = 0.5
    sponge_width: float | None = None
    sponge_strength: float = 10.0
    kind = "treadmill"
    moving_window = True

    def sponge_rate(self, grid: Grid, beta: np.ndarray) -> np.ndarray:
        """Damping rate gamma (1/tau) of the absorbing end layers, ``[B, nx]`` (beta = c_s in xi/tau per member)."""
        L = self.sponge_width if self.sponge_width is not None else 0.1 * grid.W
        x = np.arange(grid.nx) * grid.dx
        ramp = np.clip(1.0 - x / L, 0.0, None) ** 2 + np.clip(1.0 - (grid.W - x) / L, 0.0, None) ** 2
        return self.sponge_strength * np.asarray(beta, dtype=np.float64)[:, None] / L * ramp[None, :]

    @staticmethod
    def sponge_blocks(rate: np.ndarray, halo: int = SPONGE_HALO) -> list[tuple[int, int, int, int]]:
        """Column blocks of the damped layers for ``rate`` ``[B, nx]``: ``(c0, c1, w0, w1)`` per block.

        Damping the momentum of the columns where ``rate > 0`` changes the phi-rate at those nodes and one
        node beyond (the rate reads the velocity of the neighbouring nodes). So ``[w0, w1)`` is a run of
        damped columns widened by one on each side, and ``[c0, c1)`` that widened by ``halo - 1`` more: the
        phi-rate of a column slice ``[c0, c1)`` is exact on ``[w0, w1)`` (its stencil, through the lumped mass
        of the cells around the velocity's nodes, reaches 3 columns out). Runs whose slices would touch are
        merged. Empty when nothing is damped.
        """
        nx = rate.shape[-1]
        cols = np.flatnonzero((np.asarray(rate) > 0).any(axis=0))
        runs: list[list[int]] = []
        for c in cols:
            if runs and c - runs[-1][1] <= 2 * halo + 1:
                runs[-1][1] = int(c)
            else:
                runs.append([int(c), int(c)])
        return [(max(0, a - halo), min(nx, b + 1 + halo), max(0, a - 1), min(nx, b + 2)) for a, b in runs]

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
