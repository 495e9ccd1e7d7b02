"""The divergence and energy watchdog: at every sample, before it is recorded, a member whose fields are not finite,
or whose energy identity is off by more than ``diagnostics.energy_diverged``, is marked diverged and frozen at rest;
above ``diagnostics.energy_warn`` a member is logged once (docs/long-runs.md, "Divergence")."""

from __future__ import annotations

import logging
from typing import Any

import numpy as np
import torch

from torchfrac.callbacks.base import Callback
from torchfrac.callbacks.schedules import EverySample
from torchfrac.diagnostics import energy_balance, energy_error, finite_members
from torchfrac.recording import DIVERGED
from torchfrac.state import State

log = logging.getLogger("torchfrac")


def freeze(s: State, members: np.ndarray) -> State:
    """``s`` with ``members`` ([B] bool) put at rest: u = 0, p = 0, phi = 1 (an exact fixed point of the step)."""
    keep = torch.from_numpy(~members).to(s.u.device)
    k4 = keep.view(-1, 1, 1, 1)
    zero = torch.zeros((), dtype=s.u.dtype, device=s.u.device)
    return State(u=torch.where(k4, s.u, zero), p=torch.where(k4, s.p, zero),
                 phi=torch.where(k4, s.phi, torch.ones((), dtype=s.u.dtype, device=s.u.device)),
                 force=torch.where(k4, s.force, zero), rate=torch.where(k4, s.rate, zero),
                 strain=torch.where(k4, s.strain, zero), dissipated=torch.where(keep, s.dissipated, zero))


class Watchdog(Callback):
    """Marks members diverged (``recorder.mark_diverged``: status and ``diverged_time``, tau) and freezes them.

    Run by the sampler (:class:`~torchfrac.callbacks.sampler.Sampler`) at every sample: :meth:`check_finite`
    before the probe, :meth:`check_energy` with the probe's total energy (e_c xi^2) before the record. The
    energy identity E = total_energy - ramp_work - treadmill_energy is compared with its value at the first
    sample, as the series ``energy_error`` is. State: ``warned`` ([B] bool, a member logged above
    ``energy_warn``); not checkpointed (a resumed run warns again once); the divergence itself is the
    recorder's (its ``status`` and ``diverged_time`` are in the checkpoint)."""

    def __init__(self, n_members: int, energy_warn: float, energy_diverged: float):
        self.schedule = EverySample()
        self.energy_warn = float(energy_warn)
        self.energy_diverged = float(energy_diverged)
        self.warned = np.zeros(n_members, dtype=bool)

    def _diverge(self, sim: Any, newly: np.ndarray) -> None:
        sim.recorder.mark_diverged(sim.t, newly)
        sim.state = freeze(sim.state, newly)

    def check_finite(self, sim: Any) -> None:
        """Members with a non-finite field (u, p or phi) diverge now (one host read of [B] flags)."""
        rec = sim.recorder
        newly = (~finite_members(sim.state).cpu().numpy()) & (rec.status != DIVERGED)
        if newly.any():
            for b in np.flatnonzero(newly):
                log.warning("member %d diverged at t = %.4g tau (non-finite fields): frozen, its last good sample "
                            "is kept", b, sim.t)
            self._diverge(sim, newly)

    def check_energy(self, sim: Any, total: np.ndarray) -> None:
        """The energy identity against the first sample: log a member once when its relative error passes
        ``energy_warn``; a member past ``energy_diverged`` diverges (a finite blow-up, which the finiteness
        check does not see). Nothing before the first sample is recorded."""
        rec = sim.recorder
        rows = rec.series.rows
        if not all(rows.get(k) for k in ("total_energy", "ramp_work", "treadmill_energy")):
            return
        ref = energy_balance(rows["total_energy"][0], rows["ramp_work"][0], rows["treadmill_energy"][0])
        err = np.abs(energy_error(energy_balance(total, sim.ramp_work, sim.treadmill_energy), ref))
        alive = rec.status != DIVERGED
        warn = alive & ~self.warned & (err > self.energy_warn)
        for b in np.flatnonzero(warn):
            log.warning("member %d: the energy identity is off by %.2g of the initial energy at t = %.4g tau "
                        "(diagnostics.energy_warn = %g; the series energy_error has it per sample)",
                        b, err[b], sim.t, self.energy_warn)
        self.warned |= warn
        broken = alive & (err > self.energy_diverged)
        if broken.any():
            for b in np.flatnonzero(broken):
                log.warning("member %d diverged at t = %.4g tau: the energy identity is off by %.3g of the initial "
                            "energy (diagnostics.energy_diverged = %g): frozen, its last good sample is kept",
                            b, sim.t, err[b], self.energy_diverged)
            self._diverge(sim, broken)
