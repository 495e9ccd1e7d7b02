"""Tip-splitting detection on the phi field (reads phi, never changes it).

A crack crosses a node column as one run of broken nodes (phi < 1/2) along y. A crack that has split
into two branches crosses the columns just behind its most advanced point twice. :func:`branch_count`
counts, per member, the separate runs of phi < 1/2 in every column between ``near`` and ``far`` xi
behind the tip and returns the largest count (1 for a single crack, straight or oscillating: its path
has a slope |dy/dx| ~ 2 pi A / lambda < 1 and crosses a column once; 2 or more after tip-splitting),
with a y between the two lowest branches, ``fork_y``: the middle of the intact gap between them in the
column nearest the tip that holds more than one run (where they are furthest apart).
"""

from __future__ import annotations

import torch


def branch_count(phi: torch.Tensor, dx: float, y0: float, tip_x: torch.Tensor, near: float, far: float
                 ) -> tuple[torch.Tensor, torch.Tensor]:
    """``(branches, fork_y)``, each ``[B]``: the largest number of separate phi < 1/2 runs in a node column
    between ``near`` and ``far`` xi behind ``tip_x`` (window frame, xi; float, NaN where there is no tip) and
    the y (xi) of the middle of the gap between the two lowest runs in the column nearest the tip with more
    than one run (NaN if none). ``y0`` is the y of row 0."""
    p = phi[:, 0]
    _B, ny, nx = p.shape
    broken = p < 0.5
    starts = broken.clone()
    starts[:, 1:] &= ~broken[:, :-1]
    runs = starts.sum(dim=1)  # [B, nx]
    xs = torch.arange(nx, device=p.device, dtype=p.dtype) * dx
    tx = tip_x.to(p.dtype).view(-1, 1)
    inside = (xs.view(1, -1) <= tx - near) & (xs.view(1, -1) >= tx - far)
    counted = torch.where(inside, runs, torch.zeros_like(runs))
    count = counted.amax(dim=-1).to(p.dtype)
    split_cols = inside & (runs >= 2)
    col = torch.where(split_cols, torch.arange(nx, device=p.device).view(1, -1), -1).amax(dim=-1)  # [B]
    c = broken.gather(-1, col.clamp(min=0).view(-1, 1, 1).expand(-1, ny, 1)).squeeze(-1)  # [B, ny]
    j = torch.arange(ny - 1, device=p.device).view(1, -1)
    big = torch.full_like(j, ny)
    end1 = torch.where(c[:, :-1] & ~c[:, 1:], j, big).amin(dim=-1, keepdim=True)  # last row of the lowest run
    start2 = torch.where(~c[:, :-1] & c[:, 1:] & (j >= end1), j + 1, big).amin(dim=-1)  # first of the next
    fork_y = y0 + 0.5 * (end1.squeeze(-1) + start2).to(p.dtype) * dx
    nan = torch.full_like(count, float("nan"))
    no_tip = ~torch.isfinite(tx.view(-1))
    return torch.where(no_tip, nan, count), torch.where((col >= 0) & ~no_tip, fork_y, nan)
