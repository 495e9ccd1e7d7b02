"""Callbacks and writers of the run loop, and the checkpoint assembled from their states.

A :class:`Callback` has a ``schedule`` (:mod:`torchfrac.callbacks.schedules`) and acts on the simulation
when it is due: ``cb(sim)`` after a sample, or ``cb(sim, n_steps)`` after a step block for one on a
:class:`~torchfrac.callbacks.schedules.BlockInterval`. ``active(sim)`` switches it off (asked before the
schedule); ``finalize(sim, complete)`` runs at the end of every ``run()`` (``complete``: the whole run, not a
segment and not interrupted). Each callback owns its piece of the checkpoint: ``state_dict()`` returns it as
``{section: {key: value}}`` (the sections of the checkpoint file, torchfrac.checkpoint: ``host`` for
host-side bookkeeping) and ``load_state_dict(ck)`` reads its keys back from a loaded checkpoint.
:func:`merge_states` assembles a checkpoint from such pieces, refusing a key two of them claim.
"""

from __future__ import annotations

from typing import Any

from torchfrac.callbacks.schedules import Schedule


class Callback:
    """Base: acts never (schedule ``Schedule()``), keeps no state."""

    schedule: Schedule = Schedule()

    def active(self, sim: Any) -> bool:
        return True

    def initialize(self, sim: Any) -> None:
        """At the start of each ``run()``: arm the schedule."""
        self.schedule.initialize(sim)

    def __call__(self, sim: Any, *args: Any) -> None:
        raise NotImplementedError

    def finalize(self, sim: Any, complete: bool) -> None:
        """At the end of each ``run()`` (also when interrupted), before the output is written."""

    def state_dict(self) -> dict[str, Any]:
        return {}

    def load_state_dict(self, ck: dict[str, Any]) -> None:
        pass


def merge_states(parts: list[dict[str, Any]]) -> dict[str, Any]:
    """One checkpoint payload from pieces ``{key: value}`` whose dict values are sections merged key by key;
    ValueError when two pieces claim the same key (or section key)."""
    out: dict[str, Any] = {}
    for part in parts:
        for key, value in part.items():
            if key not in out:
                out[key] = dict(value) if isinstance(value, dict) else value
            elif isinstance(value, dict) and isinstance(out[key], dict):
                clash = set(value) & set(out[key])
                if clash:
                    raise ValueError(f"checkpoint: {key}.{sorted(clash)} claimed twice")
                out[key].update(value)
            else:
                raise ValueError(f"checkpoint: {key!r} claimed twice")
    return out
