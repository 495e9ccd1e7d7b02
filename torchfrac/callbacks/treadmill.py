"""The treadmill's window (``geometry=treadmill``): the shift after each sample and the absorbing end layers between
step blocks, and the energy both exchange (``treadmill_energy``). The maths of both (the shift of the fields, the
sponges' profile and damping) is torchfrac.geometry.treadmill's; these callbacks decide when, for whom, and book."""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from torchfrac.callbacks.base import Callback
from torchfrac.callbacks.schedules import BlockInterval, EverySample
from torchfrac.diagnostics import energies
from torchfrac.geometry.treadmill import damp_layers, shift_window, sponge_layers
from torchfrac.recording import DIVERGED

SPONGE_BLOCK = 0.25
"""In a treadmill the absorbing end layers damp the momentum every SPONGE_BLOCK tau of steps."""


class TreadmillWindow(Callback):
    """After every sample, shifts each member whose tip passed the window point (active in a treadmill only).

    State (checkpointed under ``host``, also in a fixed strip, where it stays zero): ``window_columns`` (int64,
    per member: columns shifted so far; x_material = x_window + columns dx) and ``treadmill_energy`` (e_c xi^2:
    what the shifts brought in and dropped, less what the sponges absorbed)."""

    def __init__(self, n_members: int):
        self.schedule = EverySample()
        self.columns = np.zeros(n_members, dtype=np.int64)
        self.energy = np.zeros(n_members)

    def active(self, sim: Any) -> bool:
        return bool(sim.geometry.moving_window)

    def __call__(self, sim: Any) -> None:
        m = sim.probed  # the sample's probe values (window frame)
        self.shift(sim, m["tip_x"], m["kinetic_energy"] + m["potential_energy"])

    def shift(self, sim: Any, win_x: np.ndarray, e_before: np.ndarray) -> None:
        """Shift every live member whose window-frame tip ``win_x`` passed the window point
        (:func:`~torchfrac.geometry.treadmill.shift_window`) and book the energy the shift brought in and dropped;
        ``e_before``: T + U of the current state per member (e_c xi^2; the probe's, so not computed twice)."""
        k = sim.geometry.shift_columns(sim.grid, win_x)
        k[sim.recorder.status == DIVERGED] = 0
        if not k.any():
            return
        seeds = [int(mb.seed) for mb in sim.members]
        sim.state = shift_window(sim.model, sim.state, k, self.columns, sim.eps_applied,
                                 float(sim.cfg.noise.amplitude), seeds)
        after = energies(sim.model, sim.state)
        e_after = (after["kinetic_energy"] + after["potential_energy"]).double().cpu().numpy()
        self.energy = self.energy + np.where(k > 0, e_after - e_before, 0.0)
        self.columns = self.columns + k

    def state_dict(self) -> dict[str, Any]:
        return {"host": {"window_columns": torch.as_tensor(self.columns.astype(np.int64)),
                         "treadmill_energy": torch.as_tensor(self.energy.astype(np.float64))}}

    def load_state_dict(self, ck: dict[str, Any]) -> None:
        self.columns = ck["host"]["window_columns"].numpy().astype(np.int64).copy()
        self.energy = ck["host"]["treadmill_energy"].numpy().copy()


class Sponge(Callback):
    """Between step blocks, damps the momentum in the treadmill's absorbing end layers and books the kinetic
    energy removed in the window's ``treadmill_energy`` (active in a treadmill only; no state of its own)."""

    def __init__(self, window: TreadmillWindow):
        self.window = window
        self.schedule = BlockInterval(SPONGE_BLOCK)
        self._blocks = None

    def active(self, sim: Any) -> bool:
        return bool(sim.geometry.moving_window)

    def __call__(self, sim: Any, n_steps: int) -> None:
        """Damp over ``n_steps`` steps (:func:`~torchfrac.geometry.treadmill.damp_layers`, on the layers' column
        slices only) and book the kinetic energy removed."""
        if self._blocks is None:
            self._blocks = sponge_layers(sim.geometry, sim.grid, sim.beta, sim.dtype, sim.device)
        sim.state, removed = damp_layers(sim.model, sim.state, self._blocks, n_steps * sim.dt)
        self.window.energy = self.window.energy - removed.double().cpu().numpy()
