"""A transverse kink of a running crack's path: the perturbation of issue 43's stability question.

Is a crack that runs straight stable, or unstable with a growth too slow to show in the run? From a checkpoint
of the steady crack, :func:`kink` moves the fields around the tip sideways by ``offset`` (xi): the crack path
bends from its line to ``offset`` over ``behind`` xi behind the tip, and the process zone ahead of it goes along;
the study then runs on and measures whether the tip's excursion decays or grows (scripts/studies/kink.py).

The move is a smooth remap f'(x, y) = f(x, y - delta(x, y)) of u, p and phi (linear interpolation between node
rows), delta = offset x a ramp in x (smoothstep up over ``behind`` xi behind the tip, flat for ``ahead`` xi
ahead of it, down again over the next ``ahead`` xi) x a taper in y (1 for |y| < H/8, smoothly 0 at |y| >= H/4),
so that the grips, the far field and the wake stay as they were. The caches (force, phi-rate, strain) are
recomputed from the moved fields (:func:`torchfrac.stepper.init_fn`); the dissipated energy is kept.
"""

from __future__ import annotations

import torch

from torchfrac.grid import Grid
from torchfrac.model import Model
from torchfrac.state import State
from torchfrac.stepper import init_fn


def _smoothstep(t: torch.Tensor) -> torch.Tensor:
    t = t.clamp(0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def kink_profile(grid: Grid, tip_x: torch.Tensor, offset: float, behind: float, ahead: float,
                 dtype: torch.dtype = torch.float64) -> torch.Tensor:
    """delta(x, y) (xi) per member, ``[B, 1, ny, nx]``, for tips at ``tip_x`` (xi, window frame, ``[B]``)."""
    x, y = grid.coords(dtype=dtype)
    tx = tip_x.to(dtype).view(-1, 1)
    up = _smoothstep((x - (tx - behind)) / behind)
    down = 1.0 - _smoothstep((x - (tx + ahead)) / ahead)
    ramp = torch.where(x.view(1, -1) <= tx, up, down)  # [B, nx]
    H = grid.H
    taper = 1.0 - _smoothstep((y.abs() - H / 8) / (H / 8))  # [ny]
    return offset * ramp.view(-1, 1, 1, grid.nx) * taper.view(1, 1, -1, 1)


def remap_rows(field: torch.Tensor, shift_rows: torch.Tensor) -> torch.Tensor:
    """f'(j) = f(j - s) along the row axis (-2) by linear interpolation, ``s`` (rows, broadcast over the
    channels) clamped to the grid."""
    ny = field.shape[-2]
    j = torch.arange(ny, dtype=shift_rows.dtype, device=field.device).view(1, 1, -1, 1)
    src = (j - shift_rows).clamp(0.0, ny - 1.0)
    j0 = src.floor().clamp(max=ny - 2).long()
    w = (src - j0).to(field.dtype)
    idx0 = j0.expand(field.shape[0], field.shape[1], -1, -1)
    lo = torch.gather(field, -2, idx0)
    hi = torch.gather(field, -2, idx0 + 1)
    return lo + w * (hi - lo)


def kink(model: Model, state: State, grid: Grid, tip_x: torch.Tensor, offset: float, behind: float = 4.0,
         ahead: float = 2.0) -> State:
    """The state with its fields around each member's tip (``tip_x``, xi, window frame) moved sideways by
    ``offset`` xi (module doc); caches recomputed, the dissipated energy kept."""
    if behind <= 0 or ahead <= 0:
        raise ValueError(f"kink: behind={behind} and ahead={ahead} (xi) must be positive")
    delta = kink_profile(grid, tip_x.detach().cpu(), offset, behind, ahead).to(state.u.device)
    rows = delta / grid.dx
    u, p, phi = (remap_rows(f, rows) for f in (state.u, state.p, state.phi))
    u = torch.where(model.free > 0, u, state.u)  # held DOF keep their prescribed displacement
    return init_fn(model, u, p, phi, state.dissipated)
