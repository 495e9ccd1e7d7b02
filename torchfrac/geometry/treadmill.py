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

The maths lives here (:meth:`Treadmill.shift_columns`, :func:`shift_window`, :meth:`Treadmill.sponge_rate`,
:func:`sponge_layers`, :func:`damp_layers`); the callbacks of torchfrac.callbacks.treadmill call it after each
sample and between step blocks and book the energy.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import torch

from torchfrac.geometry.noise import apply_noise
from torchfrac.geometry.strip import Strip, stretched_u
from torchfrac.grid import Grid
from torchfrac.model import Model, cell_weights, nodal_mass, phi_rate
from torchfrac.state import STATE_FIELDS, State
from torchfrac.stepper import init_fn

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


def _where_members(moved: torch.Tensor, new: State, old: State) -> State:
    """Per member: ``new`` where ``moved`` ([B] bool), else ``old``."""
    return State(**{f: torch.where(moved.view(-1, *[1] * (getattr(old, f).dim() - 1)), getattr(new, f),
                                   getattr(old, f)) for f in STATE_FIELDS})


def entering_phi(grid: Grid, k: np.ndarray, columns: np.ndarray, amplitude: float, seeds: list[int]) -> np.ndarray:
    """phi ``[B, ny, nx]`` whose last ``k[b]`` columns are the intact material entering member b: 1 times its
    quenched noise (amplitude, seed) at the material columns ``columns[b] + nx`` on (1 elsewhere)."""
    nx, ny = grid.nx, grid.ny
    phi = np.ones((len(k), ny, nx))
    for b in np.flatnonzero(k):
        kb = int(k[b])
        phi[b, :, nx - kb:] = apply_noise(np.ones((ny, kb)), amplitude, int(seeds[b]),
                                          first_column=int(columns[b]) + nx)
    return phi


def shift_window(model: Model, s: State, k: np.ndarray, columns: np.ndarray, eps: np.ndarray, amplitude: float,
                 seeds: list[int]) -> State:
    """The state with each member's window shifted left by ``k[b]`` columns (int64, >= 0; ``columns``: those
    shifted so far): the far wake dropped, intact material at the background strain ``eps`` (eps_yy) and at rest
    entering at the right. The velocity moves with the material (a node that becomes the left edge keeps its
    velocity while half of its lumped mass leaves with the dropped cells); force, phi-rate and strain are
    recomputed (``init_fn``); members with ``k = 0`` are returned as they were."""
    dev, dtype = s.u.device, s.u.dtype
    entering = {"u": stretched_u(model.grid, torch.tensor(eps, dtype=dtype, device=dev)),
                "v": torch.zeros_like(s.p),
                "phi": torch.from_numpy(entering_phi(model.grid, k, columns, amplitude, seeds)[:, None]).to(
                    device=dev, dtype=dtype)}
    v = s.p / nodal_mass(model, cell_weights(model, s.phi)[1])
    new = shift_fields({"u": s.u, "v": v, "phi": s.phi}, torch.from_numpy(k).to(dev), entering)
    p = new["v"] * nodal_mass(model, cell_weights(model, new["phi"])[1]) * model.free
    fresh = init_fn(model, new["u"], p, new["phi"], s.dissipated)
    return _where_members(torch.from_numpy(k > 0).to(dev), fresh, s)


SpongeBlock = tuple[int, int, int, int, torch.Tensor]
"""``(c0, c1, w0, w1, gamma)``: a column slice, the columns it is exact on (:meth:`Treadmill.sponge_blocks`) and
the damping rate on the slice, ``[B, 1, 1, c1 - c0]`` (1/tau)."""


def sponge_layers(geometry: Treadmill, grid: Grid, beta: np.ndarray, dtype: torch.dtype,
                  device: torch.device) -> list[SpongeBlock]:
    """The absorbing end layers as column blocks with their rates gamma(x) (beta: c_s per member, xi/tau)."""
    rate = geometry.sponge_rate(grid, beta)
    B = rate.shape[0]
    return [(c0, c1, w0, w1, torch.as_tensor(rate[:, c0:c1], dtype=dtype, device=device).view(B, 1, 1, -1))
            for c0, c1, w0, w1 in geometry.sponge_blocks(rate)]


def damp_layers(model: Model, s: State, blocks: list[SpongeBlock], dt_block: float) -> tuple[State, torch.Tensor]:
    """The momentum in the layers damped over ``dt_block`` tau, ``p -> p exp(-gamma dt_block)``, and the kinetic
    energy removed per member (e_c xi^2, ``[B]``). Only the layers' columns change: the momentum and the phi-rate
    are recomputed on the column slices around them, which gives what the whole field's recomputation gives
    there and leaves every other node as it was."""
    p, rate = s.p.clone(), s.rate.clone()
    removed = torch.zeros(s.p.shape[0], dtype=s.p.dtype, device=s.p.device)
    for c0, c1, w0, w1, gamma in blocks:
        f = torch.exp(-gamma * dt_block)
        phi, pb = s.phi[..., c0:c1], s.p[..., c0:c1]
        _, g_c, dg_c = cell_weights(model, phi)
        M = nodal_mass(model, g_c)
        ke = (pb * pb).sum(dim=1, keepdim=True) / M
        removed = removed + ((1.0 - f * f) * ke).sum(dim=(1, 2, 3))
        pb = pb * f
        r = phi_rate(dataclasses.replace(model, area=model.area[..., c0:c1]), phi, pb / M,
                     s.strain[..., c0 : c1 - 1], dg_c)
        p[..., w0:w1] = pb[..., w0 - c0 : w1 - c0]
        rate[..., w0:w1] = r[..., w0 - c0 : w1 - c0]
    return s.replace(p=p, rate=rate), removed / (2.0 * model.ec.view(-1) * model.beta.view(-1) ** 2)
