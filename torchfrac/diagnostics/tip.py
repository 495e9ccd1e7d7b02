"""Crack-tip tracking on the phi field (reads phi, never changes it).

Crack tip: the most advanced point (largest x) of the phi = 1/2 contour.
In each node row the rightmost crossing of phi = 1/2 is found by linear
interpolation between nodes; the tip row is the row with the largest
crossing, refined by a parabola through it and its two neighbours (not for a
blunt tip whose leading rows agree within 0.02 dx). The tip's y is the
centroid of the broken region (weight max(0, 1/2 - phi)) in the last xi
behind the tip: the crack's centre line there, robust to round-off between
nearly equal rows. A mirror-symmetric field gives y_tip = 0 exactly.

After tip-splitting the tracker follows one branch: ``band = (y_lo, y_hi)`` per member restricts it to
the rows with y_lo < y < y_hi (the other rows read as intact), i.e. to one side of the fork
(:mod:`.branches`, :class:`torchfrac.recording.Recorder`).
"""

from __future__ import annotations

import torch


def row_crossings(phi: torch.Tensor, dx: float, level: float = 0.5) -> torch.Tensor:
    """Rightmost x (xi) of the phi = level crossing in each row, ``[B, ny]``; -inf where none."""
    p = phi[:, 0]
    _B, _ny, nx = p.shape
    below = p < level
    idx = torch.arange(nx, device=p.device)
    last = torch.where(below, idx, torch.full_like(idx, -1)).amax(dim=-1)  # [B, ny]
    has = last >= 0
    i0 = last.clamp(min=0)
    i1 = (i0 + 1).clamp(max=nx - 1)
    p0 = p.gather(-1, i0.unsqueeze(-1)).squeeze(-1)
    p1 = p.gather(-1, i1.unsqueeze(-1)).squeeze(-1)
    frac = torch.where((i1 > i0) & (p1 > p0), (level - p0) / (p1 - p0), torch.zeros_like(p0))
    x = (i0.to(p.dtype) + frac.clamp(0.0, 1.0)) * dx
    return torch.where(has, x, torch.full_like(x, float("-inf")))


def in_band(phi: torch.Tensor, dx: float, y0: float, band: tuple[torch.Tensor, torch.Tensor]) -> torch.Tensor:
    """phi with every row outside ``y_lo < y < y_hi`` (``band``, each ``[B]``, xi) set to 1 (intact)."""
    ny = phi.shape[-2]
    ys = y0 + torch.arange(ny, device=phi.device, dtype=phi.dtype) * dx
    lo, hi = (b.to(device=phi.device, dtype=phi.dtype).view(-1, 1) for b in band)
    keep = (ys.view(1, -1) > lo) & (ys.view(1, -1) < hi)
    return torch.where(keep.view(keep.shape[0], 1, ny, 1), phi, torch.ones((), dtype=phi.dtype, device=phi.device))


def tip_position(phi: torch.Tensor, dx: float, y0: float, flat: float = 0.02,
                 window: float = 1.0, band: tuple[torch.Tensor, torch.Tensor] | None = None
                 ) -> tuple[torch.Tensor, torch.Tensor]:
    """Sub-grid crack tip ``(tip_x, tip_y)`` (xi), each ``[B]``; NaN where there is no crack.

    ``y0`` is the y of row 0. tip_x: the largest row crossing, refined by the
    parabola through it and its neighbours unless the leading rows agree within
    ``flat * dx`` (a blunt tip). tip_y: the centroid, weighted by
    ``max(0, 1/2 - phi)``, of the broken region in the last ``window`` xi behind
    tip_x, i.e. the crack's centre line at the tip; exact 0 for a symmetric field.
    ``band``: per-member ``(y_lo, y_hi)`` (xi) to which the search is restricted (:func:`in_band`).
    """
    if band is not None:
        phi = in_band(phi, dx, y0, band)
    xr = row_crossings(phi, dx)
    ny, nx = phi.shape[-2], phi.shape[-1]
    xmax = xr.amax(dim=-1, keepdim=True)
    n_plat = (xr >= xmax - flat * dx).sum(dim=-1)
    jt = xr.argmax(dim=-1)
    b = xr.gather(-1, jt.unsqueeze(-1)).squeeze(-1)
    a = xr.gather(-1, (jt - 1).clamp(min=0).unsqueeze(-1)).squeeze(-1)
    c = xr.gather(-1, (jt + 1).clamp(max=ny - 1).unsqueeze(-1)).squeeze(-1)
    ok = torch.isfinite(a) & torch.isfinite(c) & (jt > 0) & (jt < ny - 1) & (n_plat == 1)
    a = torch.where(ok, a, b)
    c = torch.where(ok, c, b)
    curv = a - 2.0 * b + c
    safe = torch.where(curv < 0, curv, -torch.ones_like(curv))
    s = torch.where(curv < 0, (a - c) / (2.0 * safe), torch.zeros_like(b)).clamp(-0.5, 0.5)
    x_tip = b - 0.25 * (a - c) * s
    xs = torch.arange(nx, device=phi.device, dtype=phi.dtype) * dx
    ys = y0 + torch.arange(ny, device=phi.device, dtype=phi.dtype) * dx
    cols = (xs.view(1, -1) <= x_tip.view(-1, 1)) & (xs.view(1, -1) >= x_tip.view(-1, 1) - window)
    w = torch.clamp(0.5 - phi[:, 0], min=0.0) * cols.unsqueeze(1)
    wsum = w.sum(dim=(1, 2))
    y_tip = (w * ys.view(1, -1, 1)).sum(dim=(1, 2)) / torch.where(wsum > 0, wsum, torch.ones_like(wsum))
    y_tip = torch.where(wsum > 0, y_tip, y0 + (jt.to(b.dtype) + s) * dx)
    none = ~torch.isfinite(b)
    nan = torch.full_like(b, float("nan"))
    return torch.where(none, nan, x_tip), torch.where(none, nan, y_tip)
