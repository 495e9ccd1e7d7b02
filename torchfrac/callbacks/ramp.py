"""The load ramp (``init.ramp_time``): the background strain raised from the preload's to the load's between step
blocks, its work counted (docs/numerics.md, "Initial state")."""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from torchfrac.callbacks.base import Callback
from torchfrac.callbacks.schedules import BlockInterval
from torchfrac.diagnostics import energies
from torchfrac.recording import DIVERGED
from torchfrac.state import STATE_FIELDS, State
from torchfrac.stepper import init_fn

RAMP_BLOCK = 0.1
"""During the ramp the strain is raised every RAMP_BLOCK tau of steps (between step blocks)."""


def stretch(grid, u: torch.Tensor, d_eps: np.ndarray) -> torch.Tensor:
    """u with every node's u_y raised by ``d_eps y`` (a uniform stretch increment per member)."""
    _, y = grid.coords(dtype=u.dtype, device=u.device)
    d = torch.as_tensor(np.asarray(d_eps, dtype=np.float64), dtype=u.dtype, device=u.device)
    out = u.clone()
    out[:, 1] += d.view(-1, 1, 1) * y.view(1, -1, 1)
    return out


class LoadRamp(Callback):
    """Stretches every live member to ``strain(t)`` after each block while some strain is left to apply.

    State (checkpointed under ``host``): ``eps_start`` (where the ramp starts: the preload's strain, else the
    load's), ``eps_applied`` (the strain applied now) and ``ramp_work`` (e_c xi^2, the work of the stretches)."""

    KEYS = ("eps_start", "eps_applied", "ramp_work")

    def __init__(self, eps: np.ndarray, ramp_time: float):
        self.eps = np.asarray(eps, dtype=np.float64)
        self.ramp_time = float(ramp_time)
        self.schedule = BlockInterval(RAMP_BLOCK)
        self.eps_start = self.eps.copy()
        self.eps_applied = self.eps.copy()
        self.ramp_work = np.zeros(len(self.eps))

    def start_at(self, eps_start: np.ndarray) -> None:
        """Start the ramp from ``eps_start`` (applied now)."""
        self.eps_start = np.asarray(eps_start, dtype=np.float64).copy()
        self.eps_applied = self.eps_start.copy()

    def strain(self, t: float) -> np.ndarray:
        """Background strain applied at time t (tau): from ``eps_start`` to the load's over the ramp time,
        ``eps_start + (eps - eps_start) s(t / ramp_time)`` with ``s(x) = 3 x^2 - 2 x^3`` (zero rate at both ends)."""
        T = self.ramp_time
        x = 1.0 if T <= 0 else min(max(t / T, 0.0), 1.0)
        return self.eps_start + (self.eps - self.eps_start) * (x * x * (3.0 - 2.0 * x))

    def active(self, sim: Any) -> bool:
        """Whether the ramp still has strain to apply (to a live member)."""
        return bool(np.any(self.eps_applied != self.eps) and np.any(sim.recorder.status != DIVERGED))

    def __call__(self, sim: Any, n_steps: int | None = None) -> None:
        """Stretch every member uniformly to the strain of the ramp at ``sim.t``; count its work."""
        target = self.strain(sim.t)
        d_eps = np.where(sim.recorder.status == DIVERGED, 0.0, target - self.eps_applied)
        if not np.any(d_eps != 0.0):
            return
        s, model = sim.state, sim.model
        before = energies(model, s)["potential_energy"].double().cpu().numpy()
        fresh = init_fn(model, stretch(sim.grid, s.u, d_eps), s.p, s.phi, s.dissipated)
        moved = torch.from_numpy(d_eps != 0.0).to(sim.device)
        sim.state = State(**{f: torch.where(moved.view(-1, *[1] * (getattr(s, f).dim() - 1)), getattr(fresh, f),
                                            getattr(s, f)) for f in STATE_FIELDS})
        after = energies(model, sim.state)["potential_energy"].double().cpu().numpy()
        self.ramp_work = self.ramp_work + np.where(d_eps != 0.0, after - before, 0.0)
        self.eps_applied = np.where(d_eps != 0.0, target, self.eps_applied)

    def state_dict(self) -> dict[str, Any]:
        return {"host": {k: torch.as_tensor(getattr(self, k).astype(np.float64)) for k in self.KEYS}}

    def load_state_dict(self, ck: dict[str, Any]) -> None:
        for k in self.KEYS:
            setattr(self, k, ck["host"][k].numpy().copy())
