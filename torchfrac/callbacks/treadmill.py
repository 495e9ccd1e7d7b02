"""The treadmill's window (``geometry=treadmill``, torchfrac.geometry.treadmill): the shift after each sample and
the absorbing end layers between step blocks, and the energy both exchange (``treadmill_energy``)."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import torch

from torchfrac.callbacks.base import Callback
from torchfrac.callbacks.schedules import BlockInterval, EverySample
from torchfrac.diagnostics import energies
from torchfrac.geometry import shift_fields, stretched_u
from torchfrac.geometry.noise import apply_noise
from torchfrac.model import cell_weights, nodal_mass, phi_rate
from torchfrac.recording import DIVERGED
from torchfrac.state import STATE_FIELDS, State
from torchfrac.stepper import init_fn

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
        """Shift every member whose window-frame tip ``win_x`` passed the window point; ``e_before``: T + U of
        the current state per member (e_c xi^2; the probe's, so not computed twice)."""
        k = sim.geometry.shift_columns(sim.grid, win_x)
        k[sim.recorder.status == DIVERGED] = 0
        if not k.any():
            return
        s, model, dev = sim.state, sim.model, sim.device
        nx, ny = sim.grid.nx, sim.grid.ny
        phi_in = np.ones((len(k), ny, nx))
        amp = float(sim.cfg.noise.amplitude)
        for b in np.flatnonzero(k):
            kb = int(k[b])
            phi_in[b, :, nx - kb:] = apply_noise(np.ones((ny, kb)), amp, int(sim.members[b].seed),
                                                 first_column=int(self.columns[b]) + nx)
        entering = {"u": stretched_u(sim.grid, torch.tensor(sim.eps_applied, dtype=sim.dtype, device=dev)),
                    "p": torch.zeros_like(s.p),
                    "phi": torch.from_numpy(phi_in[:, None]).to(device=dev, dtype=sim.dtype)}
        kt = torch.from_numpy(k).to(dev)
        # the velocity moves with the material (a node that becomes the left edge keeps its velocity while half
        # of its lumped mass leaves with the dropped cells)
        v = s.p / nodal_mass(model, cell_weights(model, s.phi)[1])
        entering["v"] = entering.pop("p")
        new = shift_fields({"u": s.u, "v": v, "phi": s.phi}, kt, entering)
        p = new["v"] * nodal_mass(model, cell_weights(model, new["phi"])[1]) * model.free
        fresh = init_fn(model, new["u"], p, new["phi"], s.dissipated)
        moved = torch.from_numpy(k > 0).to(dev)
        sim.state = State(**{f: torch.where(moved.view(-1, *[1] * (getattr(s, f).dim() - 1)), getattr(fresh, f),
                                            getattr(s, f)) for f in STATE_FIELDS})
        after = energies(model, sim.state)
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
        """Damp over ``n_steps`` steps. Only the layers' columns are touched: the momentum and the phi-rate are
        recomputed on column slices around them (``Treadmill.sponge_blocks``), which gives what the whole
        field's recomputation gives there and leaves every other node as the step left it."""
        if self._blocks is None:
            rate = sim.geometry.sponge_rate(sim.grid, sim.beta)
            B = len(sim.members)
            self._blocks = [(c0, c1, w0, w1, torch.as_tensor(rate[:, c0:c1], dtype=sim.dtype,
                                                             device=sim.device).view(B, 1, 1, -1))
                            for c0, c1, w0, w1 in sim.geometry.sponge_blocks(rate)]
        s, model = sim.state, sim.model
        p, rate = s.p.clone(), s.rate.clone()
        removed = torch.zeros(len(sim.members), dtype=sim.dtype, device=sim.device)
        for c0, c1, w0, w1, gamma in self._blocks:
            f = torch.exp(-gamma * (n_steps * sim.dt))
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
        sim.state = s.replace(p=p, rate=rate)
        removed = removed / (2.0 * model.ec.view(-1) * model.beta.view(-1) ** 2)
        self.window.energy = self.window.energy - removed.double().cpu().numpy()
