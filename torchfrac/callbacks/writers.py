"""The writers of the run loop: snapshots at specified times and the checkpointer on a tau and a wall-clock
schedule."""

from __future__ import annotations

from typing import Any

from torchfrac.callbacks.base import Callback
from torchfrac.callbacks.schedules import AnyOf, Schedule, SpecifiedTimes, TimeInterval, WallTimeInterval


class Snapshots(Callback):
    """A snapshot at the first sample at or after each of ``times`` (one per sample), and one at the end of a
    complete run unless the last sample already has one (that one is not streamed: run.nc holds it)."""

    def __init__(self, times):
        self.schedule = SpecifiedTimes(times)

    def __call__(self, sim: Any) -> None:
        sim._snapshot()

    def finalize(self, sim: Any, complete: bool) -> None:
        shots = sim.recorder.snapshots
        if complete and (not shots or shots[-1][0] != sim.t):
            sim._snapshot(stream=False)


class Checkpointer(Callback):
    """Writes ``sim.save_checkpoint()`` (beside ``output.path``; inactive without one) every ``interval`` tau
    and at the first sample after each ``wall_interval`` seconds of wall time since the last checkpoint (either
    restarts both), and at the end of every run (also an interrupted one). None switches a cadence off. The
    checkpoint itself is assembled from the state of the simulation's parts
    (:meth:`~torchfrac.simulation.Simulation.checkpoint_payload`); the checkpointer keeps no state."""

    def __init__(self, interval: float | None, wall_interval: float | None):
        parts: list[Schedule] = []
        if interval:
            parts.append(TimeInterval(interval))
        if wall_interval:
            parts.append(WallTimeInterval(wall_interval))
        self.schedule = AnyOf(*parts)

    def active(self, sim: Any) -> bool:
        return sim.checkpoint_file is not None

    def __call__(self, sim: Any) -> None:
        sim.save_checkpoint()

    def finalize(self, sim: Any, complete: bool) -> None:
        if self.active(sim):
            sim.save_checkpoint()
