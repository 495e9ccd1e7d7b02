"""In-process memo of the start's static relaxations (:func:`~torchfrac.relax.relax`, ``relax_joint``).

A sweep run in one process (Hydra's basic launcher, a dt scan, the API in a loop, the test suite) often starts
many runs from the same seed crack, strip and load, and the relaxation of a small strip takes far longer than
its first steps. The relaxation is a deterministic function of the model, the given fields, its keyword
arguments and torch's intra-op thread count (kept in the key, though the relaxation's own sums no longer depend
on it: :func:`torchfrac.relax.member_sum`), so the first result is
kept and handed out again: bitwise what recomputing it would give. Entries are keyed by a SHA-1 of all of
those, hold copies (a caller may change what it gets), and go oldest first beyond :data:`MAX_BYTES`.
``TORCHFRAC_START_CACHE=0`` turns the memo off. :func:`torchfrac.start_file.relaxation` asks it first
(:func:`lookup`) and hands it each new result (:func:`keep`).
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import os
from collections import OrderedDict
from collections.abc import Callable
from typing import Any

import numpy as np
import torch

MAX_BYTES = 256 * 2**20
"""Largest total size of the kept tensors (bytes); a larger result is returned but not kept."""

_CACHE: OrderedDict[str, tuple[Any, int]] = OrderedDict()


def enabled() -> bool:
    return os.environ.get("TORCHFRAC_START_CACHE", "1") != "0"


def _feed(h: Any, obj: Any) -> None:
    """Add ``obj`` to the hash: tensors and arrays by dtype, shape and bytes, dataclasses field by field."""
    if isinstance(obj, torch.Tensor):
        t = obj.detach().contiguous().cpu()
        h.update(f"T{t.dtype}{tuple(t.shape)}".encode())
        h.update(t.view(torch.uint8).numpy().tobytes() if t.numel() else b"")
    elif isinstance(obj, np.ndarray):
        h.update(f"A{obj.dtype}{obj.shape}".encode())
        h.update(np.ascontiguousarray(obj).tobytes())
    elif dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        h.update(type(obj).__qualname__.encode())
        for f in dataclasses.fields(obj):
            h.update(f.name.encode())
            _feed(h, getattr(obj, f.name))
    elif isinstance(obj, (list, tuple)):
        h.update(f"L{len(obj)}".encode())
        for x in obj:
            _feed(h, x)
    elif isinstance(obj, dict):
        h.update(f"D{len(obj)}".encode())
        for k in sorted(obj):
            h.update(repr(k).encode())
            _feed(h, obj[k])
    elif obj is None or isinstance(obj, (bool, int, float, str, torch.dtype, torch.device)):
        h.update(f"{type(obj).__name__}:{obj!r}".encode())
    else:
        raise TypeError(f"start_cache: cannot key a {type(obj).__name__}")


def key(fn: Callable, *args: Any, **kwargs: Any) -> str:
    """The memo key of ``fn(*args, **kwargs)`` under the current thread count."""
    h = hashlib.sha1(f"{fn.__module__}.{fn.__qualname__}|threads={torch.get_num_threads()}".encode())
    _feed(h, list(args))
    _feed(h, kwargs)
    return h.hexdigest()


def _copy(result: Any) -> Any:
    if isinstance(result, torch.Tensor):
        return result.clone()
    if isinstance(result, tuple):
        return tuple(_copy(x) for x in result)
    return copy.deepcopy(result)


def _nbytes(result: Any) -> int:
    if isinstance(result, torch.Tensor):
        return result.numel() * result.element_size()
    if isinstance(result, tuple):
        return sum(_nbytes(x) for x in result)
    return 0


def lookup(k: str) -> Any | None:
    """A copy of the result kept under the key ``k`` (:func:`key`), None where none is (or the memo is off)."""
    if not enabled() or k not in _CACHE:
        return None
    _CACHE.move_to_end(k)
    return _copy(_CACHE[k][0])


def keep(k: str, result: Any) -> None:
    """Keep a copy of ``result`` under ``k`` (not where it alone is larger than :data:`MAX_BYTES`, or the memo is
    off), forgetting the oldest beyond that."""
    size = _nbytes(result)
    if not enabled() or size > MAX_BYTES:
        return
    _CACHE[k] = (_copy(result), size)
    while sum(s for _, s in _CACHE.values()) > MAX_BYTES:
        _CACHE.popitem(last=False)


def clear() -> None:
    """Forget every kept relaxation."""
    _CACHE.clear()
