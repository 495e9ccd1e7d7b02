"""Sampling: at every output interval the probe reads the state (tips, branches, energies, J-integral parts; one
host transfer of [B] values each), the watchdog marks what diverged, and the recorder keeps the sample in the
material frame (torchfrac.recording)."""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from torchfrac.callbacks.base import Callback
from torchfrac.callbacks.schedules import SampleInterval
from torchfrac.callbacks.watchdog import Watchdog
from torchfrac.diagnostics.probe import probe
from torchfrac.recording import Recorder

SAMPLED = ("tip_x", "tip_y", "d", "kinetic_energy", "elastic_energy", "surface_energy", "potential_energy",
           "dissipated_energy", "total_energy", "window_offset", "treadmill_energy", "ramp_work", "applied_eps_yy",
           "J_Ax", "J_Ay", "J_B", "J_Cx", "J_Cy", "branches")
"""The series every sample records (and streams); a geometry with two tips adds ``left_tip_x``, ``left_tip_y``."""


def sampled_names(two_tips: bool) -> tuple[str, ...]:
    """The series a run records, in the order they are streamed."""
    return (*SAMPLED, "left_tip_x", "left_tip_y") if two_tips else SAMPLED


class Sampler(Callback):
    """Takes a sample every ``output.interval`` tau (:class:`~torchfrac.callbacks.schedules.SampleInterval`) and at
    the start: :meth:`Watchdog.check_finite <torchfrac.callbacks.watchdog.Watchdog.check_finite>`, the probe,
    :meth:`Watchdog.check_energy <torchfrac.callbacks.watchdog.Watchdog.check_energy>`, then the record: tips in
    the material frame (x_material = x_window + window_offset, xi), the treadmill's and the ramp's books, the
    end and arrest criteria. ``probed`` keeps the last probe's values (window frame) for the callbacks after the
    sample (the treadmill's shift). Its piece of the checkpoint is the recorder's (``host`` bookkeeping and
    ``series``)."""

    def __init__(self, recorder: Recorder, watchdog: Watchdog, interval: float):
        self.recorder = recorder
        self.watchdog = watchdog
        self.schedule = SampleInterval(interval)
        self.probed: dict[str, np.ndarray] = {}

    def __call__(self, sim: Any) -> None:
        rec, geo, dg = self.recorder, sim.geometry, sim.cfg.diagnostics
        self.watchdog.check_finite(sim)
        band = rec.band()
        if band is not None:
            band = tuple(torch.from_numpy(b) for b in band)
        m = {k: v.detach().double().cpu().numpy()
             for k, v in probe(sim.model, sim.state, geo.two_tips, sim.J_half_length, sim.J_half_height,
                               dg.branch_near, dg.branch_far, band).items()}
        self.watchdog.check_energy(sim, m["total_energy"])
        off = sim.window_offset
        values = {**m, "tip_x": m["tip_x"] + off, "window_offset": off.copy(),
                  "treadmill_energy": sim.treadmill_energy.copy(), "ramp_work": sim.ramp_work.copy(),
                  "applied_eps_yy": sim.eps_applied.copy()}
        at_end = m["lead_x"] >= sim.grid.W - geo.end_margin
        track = [values["tip_x"]]
        if geo.two_tips:
            at_end |= m["left_tip_x"] <= geo.end_margin
            track.append(m["left_tip_x"])
        rec.record(sim.t, values, at_end, np.stack(track, axis=1))
        self.probed = m

    def state_dict(self) -> dict[str, Any]:
        return self.recorder.state_dict()

    def load_state_dict(self, ck: dict[str, Any]) -> None:
        self.recorder.load_state_dict(ck)
