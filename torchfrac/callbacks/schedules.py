"""When a callback acts: schedules on simulated time, on specified times, on wall-clock time, between step blocks.

The run loop (:meth:`torchfrac.simulation.Simulation.run`) asks a callback's schedule after every sample
(:meth:`Schedule.due`) and tells it when the callback ran (:meth:`Schedule.fired`), so an interval counts from
the callback's last action; :meth:`Schedule.initialize` arms it at the start of each ``run()`` from the
simulation's clock (a resumed or segmented run re-arms from its own ``t``, so schedules keep no checkpoint
state). Times are tau; a time is reached within ``EPS`` (the sample grid is whole steps of dt).

As Oceananigans' ``TimeInterval`` / ``SpecifiedTimes`` / ``WallTimeInterval`` / ``OrSchedule`` and Dedalus'
``sim_dt`` / ``wall_dt`` cadences, acting at the first sample at or after the scheduled moment.
:class:`BlockInterval` is the cadence of the callbacks that act between step blocks inside an output
interval (the load ramp, the treadmill's sponges): the loop steps at most that long between two calls.
"""

from __future__ import annotations

import math
import time
from typing import Any

EPS = 1e-9


class Schedule:
    """Base: never due."""

    def initialize(self, sim: Any) -> None:
        """Arm the schedule at the start of a ``run()`` (``sim.t`` is the current time)."""

    def due(self, sim: Any) -> bool:
        """Whether the callback acts at this sample."""
        return False

    def fired(self, sim: Any) -> None:
        """The callback acted at ``sim.t``: start the next interval from here."""


class TimeInterval(Schedule):
    """Due at the first sample at or after each multiple of ``interval`` (tau)."""

    def __init__(self, interval: float):
        if not interval > 0:
            raise ValueError(f"TimeInterval: interval must be > 0, not {interval!r}")
        self.interval = float(interval)
        self.next = math.inf

    def _arm(self, t: float) -> None:
        self.next = (math.floor(t / self.interval + EPS) + 1) * self.interval

    def initialize(self, sim: Any) -> None:
        self._arm(sim.t)

    def due(self, sim: Any) -> bool:
        return sim.t >= self.next - EPS

    def fired(self, sim: Any) -> None:
        self._arm(sim.t)


class SpecifiedTimes(Schedule):
    """Due at the first sample at or after each of ``times`` (tau), once per sample however many it passed."""

    def __init__(self, times):
        self.times = sorted(float(t) for t in times)
        self.pending: list[float] = []

    def initialize(self, sim: Any) -> None:
        self.pending = [t for t in self.times if sim.t + EPS < t]

    def due(self, sim: Any) -> bool:
        return bool(self.pending) and sim.t >= self.pending[0] - EPS

    def fired(self, sim: Any) -> None:
        while self.pending and sim.t >= self.pending[0] - EPS:
            self.pending.pop(0)


class WallTimeInterval(Schedule):
    """Due at the first sample once ``seconds`` of wall time (``time.monotonic``) have passed since the
    simulation's work was last saved (``sim.unsaved_since``: when it was built, so a start's static relaxation
    counts, or its last checkpoint; the start of the run where it has no such attribute) or since the callback's
    last action."""

    def __init__(self, seconds: float):
        if not seconds > 0:
            raise ValueError(f"WallTimeInterval: seconds must be > 0, not {seconds!r}")
        self.seconds = float(seconds)
        self.next = math.inf

    def initialize(self, sim: Any) -> None:
        now = time.monotonic()
        self.next = min(now, getattr(sim, "unsaved_since", now)) + self.seconds

    def due(self, sim: Any) -> bool:
        return time.monotonic() >= self.next

    def fired(self, sim: Any) -> None:
        self.next = time.monotonic() + self.seconds


class AnyOf(Schedule):
    """Due when any of ``schedules`` is (asked in order, up to the first that is); when the callback acts, every
    one of them restarts its interval. Empty: never due."""

    def __init__(self, *schedules: Schedule):
        self.schedules = schedules

    def initialize(self, sim: Any) -> None:
        for s in self.schedules:
            s.initialize(sim)

    def due(self, sim: Any) -> bool:
        return any(s.due(sim) for s in self.schedules)

    def fired(self, sim: Any) -> None:
        for s in self.schedules:
            s.fired(sim)


class EverySample(Schedule):
    """Due at every sample."""

    def due(self, sim: Any) -> bool:
        return True


class BlockInterval(Schedule):
    """Between step blocks: the loop steps at most ``interval`` (tau, in whole steps, at least one) between two
    calls of the callback, and splits each output interval so (the blocks restart at every sample)."""

    def __init__(self, interval: float):
        self.interval = float(interval)

    def steps(self, dt: float) -> int:
        return max(1, round(self.interval / dt))


class SampleInterval(BlockInterval):
    """The output interval (``output.interval``, tau): the loop samples every ``steps(dt)`` steps (whole steps,
    at least one; so samples lie ``steps(dt) dt`` apart) and at the start; the other schedules are asked at
    those samples."""
