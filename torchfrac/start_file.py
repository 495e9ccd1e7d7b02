"""The start's static relaxation on disk (``start.pt`` beside ``output.path``), so that no stop loses it.

A full-size start relaxes for half an hour or more (fig4a at 2.05 M nodes: 19 relaxations of phi, 322
V-cycles, 26 min on one thread of the 2-core VM) before the run writes its first checkpoint. :func:`relaxation` runs it pausable
(:func:`torchfrac.relax.relax_joint`'s ``pause`` / ``carry``): its state goes to the file every ``every`` seconds
of wall time and at a SIGINT/SIGTERM, which then stops it (:class:`~torchfrac.errors.StartInterrupted`); the
finished relaxation goes there too. A later start of the same relaxation (the same command again) goes on from
the file, or takes the finished result from it, bitwise what an uninterrupted start gives. The file is keyed like
the in-process memo (:func:`torchfrac.start_cache.key`: a SHA-1 of the model, the given fields, the keyword
arguments and the thread count); another start's file is not used, and is replaced.

The file is a ``torch.load(weights_only=True)``-safe dict: ``format`` ``"torchfrac-start"``, ``key``, ``saved``
(ISO time) and ``carry`` (the relaxation's state: tensors, ints, floats, bools and its ``stage``; ``"done"`` with
the ``result`` once it has finished).
"""

from __future__ import annotations

import logging
import os
import pickle
import time
from collections.abc import Callable
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import torch

from torchfrac import start_cache
from torchfrac.checkpoint import save_atomic
from torchfrac.errors import StartInterrupted
from torchfrac.interrupt import StopOnSignals

log = logging.getLogger("torchfrac")

FORMAT = "torchfrac-start"
FILENAME = "start.pt"

STORE_ENV = "TORCHFRAC_START_STORE"
"""Environment variable naming a directory of finished starts shared by runs (``KEY.pt``, the same format):
a run whose relaxation has the same key (the same model, fields, arguments and thread count; e.g. fig3b's four
loads and fig4a's ell0/xi = 1.45 member, which all relax the same preload at G0/Gamma0 = 0.9) takes it from
there, and a run that finishes one puts it there. Unset: no store (scripts/studies/campaign.py sets it to
``RUNS/.starts``)."""


def store_path(key: str) -> Path | None:
    """Where the start store (:data:`STORE_ENV`) keeps the finished relaxation ``key``; None without a store."""
    store = os.environ.get(STORE_ENV)
    return Path(store) / f"{key}.pt" if store else None


def path_for(output_path: str | os.PathLike[str] | None) -> Path | None:
    """Where a run with this ``output.path`` keeps its start: ``start.pt`` beside it (None without one)."""
    return None if not output_path else Path(output_path).with_name(FILENAME)


def load(path: Path, key: str, device: torch.device | str = "cpu") -> dict[str, Any] | None:
    """The carry saved in ``path`` for the relaxation ``key``; None where there is no file or it is another
    start's or unreadable (logged)."""
    if not path.is_file():
        return None
    try:
        saved = torch.load(path, map_location=device, weights_only=True)
    except (RuntimeError, OSError, EOFError, ValueError, pickle.UnpicklingError) as e:
        log.warning("init: %s is not a readable saved start (%s); the relaxation starts afresh", path, e)
        return None
    if not isinstance(saved, dict) or saved.get("format") != FORMAT or saved.get("key") != key:
        log.info("init: %s holds another start's relaxation; this one starts afresh and replaces it", path)
        return None
    return saved["carry"]


def save(path: Path, key: str, carry: dict[str, Any]) -> float:
    """Write ``carry`` atomically (torchfrac.checkpoint.save_atomic); returns the seconds it took."""
    return save_atomic(path, {"format": FORMAT, "key": key, "saved": datetime.now(UTC).isoformat(timespec="seconds"),
                              "carry": {k: v.detach().cpu() if isinstance(v, torch.Tensor) else v
                                        for k, v in carry.items()}})


def describe(carry: dict[str, Any]) -> str:
    """Where a saved relaxation stands, in words (with, between relaxations of phi, the largest phi change of the
    last one, which stops the members at ``init.phi_tol``)."""
    stage = carry["stage"]
    if stage == "outer":
        change = carry.get("change")
        last = (f", the last one's largest phi change {float(change.max()):.2g}"
                if isinstance(change, torch.Tensor) and change.numel() and carry["outer"] > 0 else "")
        return f"after {carry['outer']} relaxation(s) of phi, {carry['cycles']} V-cycles{last}"
    return f"in its {stage} relaxation of u, after {carry['cycles']} V-cycles"


PROGRESS_EVERY = 60.0
"""Seconds of wall time between the progress lines of a long relaxation (none for one that ends sooner: the
default run relaxes in ~8 s, a full-size start for ~26 min)."""


def _keep(shared: Path | None, key: str, result: tuple) -> None:
    """A finished relaxation into the in-process memo and the start store (where there is one and it lacks it);
    a store that cannot be written is logged and left."""
    start_cache.keep(key, result)
    if shared is None or shared.is_file():
        return
    try:
        shared.parent.mkdir(parents=True, exist_ok=True)
        save(shared, key, {"stage": "done", "result": result})
        log.info("init: the start's relaxation put in the start store %s (%s)", shared, STORE_ENV)
    except OSError as e:
        log.warning("init: the start store %s cannot take the start (%s); the run goes on", shared, e)


class Saver:
    """The relaxation's pause hook: saves its carry to ``path`` every ``every`` seconds (None: only at a stop)
    and, once ``signals`` received one, saves and stops it; between saves, logs where it stands every
    ``progress_every`` seconds (default :data:`PROGRESS_EVERY`)."""

    def __init__(self, path: Path, key: str, every: float | None, signals: StopOnSignals,
                 progress_every: float | None = None):
        self.path, self.key, self.every, self.signals = path, key, every, signals
        self.progress_every = PROGRESS_EVERY if progress_every is None else progress_every
        self.began = self.last = self.noted = time.monotonic()
        self.saves = 0

    def __call__(self, carry: dict[str, Any]) -> bool:
        stop = self.signals.received is not None
        now = time.monotonic()
        if stop or (self.every and now - self.last >= self.every):
            secs = save(self.path, self.key, carry)
            self.saves += 1
            self.last = self.noted = time.monotonic()
            log.info("init: the start's relaxation (%s) saved to %s (%.2f s)", describe(carry), self.path, secs)
        elif now - self.noted >= self.progress_every:
            self.noted = now
            log.info("init: relaxing the start: %s, %.0f s so far", describe(carry), now - self.began)
        return stop


def relaxation(fn: Callable[..., tuple], *args: Any, path: Path | None, every: float | None = None,
               **kwargs: Any) -> tuple[tuple, str]:
    """``fn(*args, **kwargs)`` (a relaxation with ``pause`` and ``carry``: torchfrac.relax), through the
    in-process memo and, with a ``path``, the file there. Returns ``(result, how)``, how ``"computed"``,
    ``"memo"`` (an identical start earlier in this process), ``"file"`` (the finished relaxation saved there),
    ``"store"`` (another run's, from the start store, :data:`STORE_ENV`) or ``"continued"`` (a relaxation
    stopped part-way, gone on with). A finished relaxation also goes to the store. Raises StartInterrupted
    when a SIGINT/SIGTERM stopped it (its state saved)."""
    try:
        k = start_cache.key(fn, *args, **kwargs)
    except TypeError:  # an argument without a value to key: neither memo nor file
        return fn(*args, **kwargs), "computed"
    hit = start_cache.lookup(k)
    if hit is not None:
        return hit, "memo"
    device = next((a.device for a in args if isinstance(a, torch.Tensor)), "cpu")
    shared = store_path(k)
    stored = load(shared, k, device) if shared is not None else None
    if stored is not None and stored["stage"] == "done":
        result = tuple(stored["result"])
        start_cache.keep(k, result)
        return result, "store"
    if path is None:
        result = fn(*args, **kwargs)
        _keep(shared, k, result)
        return result, "computed"
    carry = load(path, k, device)
    if carry is not None and carry["stage"] == "done":
        result = tuple(carry["result"])
        _keep(shared, k, result)
        return result, "file"
    if carry is not None:
        log.info("init: going on with the start's relaxation saved in %s (%s)", path, describe(carry))
    with StopOnSignals(f"when the start's relaxation reaches its next V-cycle (its state is saved in {path})"
                       ) as signals:
        result = fn(*args, pause=Saver(path, k, every, signals), carry=carry, **kwargs)
    if not result[-1].get("stopped"):
        save(path, k, {"stage": "done", "result": result})
        _keep(shared, k, result)
    if signals.received is not None:  # also where the relaxation ended before a pause could stop it (one grid)
        raise StartInterrupted(signals.name, path)
    return result, "computed" if carry is None else "continued"
