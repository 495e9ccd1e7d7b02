"""Checkpoints: the complete restartable state of a run in one ``torch.load(weights_only=True)``-safe file.

A checkpoint is a dict of tensors, strings, ints and floats only (no pickled
objects), so loading it runs no code:

- ``format`` ``"torchfrac-checkpoint"``, ``format_version`` (int),
  ``torchfrac_version``, ``torch_version`` (str);
- ``config_yaml``: the resolved config of the run that wrote it;
- ``step`` (int), ``t`` (float, tau);
- ``state``: the :class:`~torchfrac.state.State` fields (tensors, on CPU);
- ``host``: the simulation's host-side bookkeeping (tensors: member
  status, divergence times, path length, tip tracking, the treadmill's
  window offsets in columns and the energy its shifts brought in, the
  load ramp's strains and work);
- ``series``: the time series recorded so far (``time`` [T] and each
  variable [T, B], float64), so a resumed run rewrites them exactly;
- ``rng``: ``torch`` CPU generator state (uint8 tensor) and, when CUDA
  is present, the CUDA generator states.

The payload is assembled (``Checkpointer.payload``, torchfrac.callbacks.writers)
from the pieces its parts own (``state_dict()``: the simulation's clock, state
and RNG; the sampler's, i.e. the recorder's ``host`` keys and ``series``; each
callback's ``host`` keys, torchfrac.callbacks), merged section by section; each
part reads its keys back (``load_state_dict``). The layout is that of format 3 as the simulation listed
it by hand before, so checkpoints of either code resume in the other.

Writes are atomic: the file is written beside the target under a temporary
name, flushed to disk, then renamed over the previous checkpoint, so a crash
at any moment leaves the previous complete checkpoint in place.
"""

from __future__ import annotations

import importlib.metadata
import os
import pickle
import time
from pathlib import Path
from typing import Any

import torch

from torchfrac.errors import ConfigError

FORMAT = "torchfrac-checkpoint"
FORMAT_VERSION = 3  # 2: treadmill window offsets and energy, J-integral series; 3: branches and the split state
FILENAME = "checkpoint.pt"


def _version() -> str:
    try:
        return importlib.metadata.version("torchfrac")
    except importlib.metadata.PackageNotFoundError:
        return "0+unknown"


def rng_state() -> dict[str, Any]:
    """The global torch generator states (CPU, and CUDA when initialised)."""
    out: dict[str, Any] = {"torch": torch.get_rng_state()}
    if torch.cuda.is_available() and torch.cuda.is_initialized():
        out["cuda"] = [s for s in torch.cuda.get_rng_state_all()]
    return out


def set_rng_state(rng: dict[str, Any]) -> None:
    """Restore what :func:`rng_state` returned."""
    torch.set_rng_state(rng["torch"])
    if "cuda" in rng and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(rng["cuda"])


def save_atomic(path: Path, obj: Any) -> float:
    """``torch.save(obj)`` to ``path`` atomically (a temporary file beside it, flushed to disk, renamed over it;
    the directory made where missing); returns the seconds it took."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    t0 = time.perf_counter()
    try:
        with open(tmp, "wb") as f:
            torch.save(obj, f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return time.perf_counter() - t0


def save_checkpoint(path: str | os.PathLike[str], payload: dict[str, Any]) -> tuple[Path, float, int]:
    """Write ``payload`` (plus format and version fields) atomically; return (path, seconds, bytes)."""
    path = Path(path)
    full = {"format": FORMAT, "format_version": FORMAT_VERSION, "torchfrac_version": _version(),
            "torch_version": str(torch.__version__), **payload}
    secs = save_atomic(path, full)
    return path, secs, path.stat().st_size


def checkpoint_path(where: str | os.PathLike[str]) -> Path:
    """The checkpoint file named by ``where``: the file itself, or ``checkpoint.pt`` in a run directory."""
    p = Path(where)
    if p.is_dir():
        p = p / FILENAME
    if not p.is_file():
        raise ConfigError(f"resume={str(where)!r}: no checkpoint file {str(p)!r}")
    return p


def load_checkpoint(where: str | os.PathLike[str]) -> dict[str, Any]:
    """Load a checkpoint (``weights_only=True``: no code runs); ValueError when it is not one of ours."""
    p = checkpoint_path(where)
    try:
        ck = torch.load(p, map_location="cpu", weights_only=True)
    except (RuntimeError, OSError, EOFError, ValueError, pickle.UnpicklingError) as e:
        raise ConfigError(f"resume={str(where)!r}: {str(p)!r} is not a readable torchfrac checkpoint ({e})") from None
    if not isinstance(ck, dict) or ck.get("format") != FORMAT:
        raise ConfigError(f"resume={str(where)!r}: {str(p)!r} is not a torchfrac checkpoint")
    if ck.get("format_version") != FORMAT_VERSION:
        raise ConfigError(f"resume={str(where)!r}: checkpoint format {ck.get('format_version')} is not the supported "
                         f"version {FORMAT_VERSION}")
    ck["path"] = str(p)
    return ck


def flatten(d: Any, prefix: str = "") -> dict[str, Any]:
    """Nested dicts to ``{"a.b.c": value}``."""
    out: dict[str, Any] = {}
    if isinstance(d, dict):
        for k, v in d.items():
            out.update(flatten(v, f"{prefix}{k}."))
        return out
    out[prefix[:-1]] = d
    return out


# Keys that may differ between a checkpoint's config and the config that resumes it. solver.* only picks
# how the same step is evaluated (eager, fused kernel, torch.compile: results agree to round-off);
# diagnostics.* only what is measured and flagged (J contour, branch columns, energy watchdog levels), so a
# checkpoint written before a diagnostics key existed still resumes. material.void_quench is a regularisation
# of the scheme like time.phi_keep (it zeroes the momentum of void nodes after each step), so that a numerics
# check can switch both off from a checkpoint instead of from t = 0. geometry.sponge_strength is the treadmill's
# absorbing end layers (a boundary treatment the paper does not describe): the kink study switches them off
# from a steady crack's checkpoint to see whether waves reflected at the window's ends perturb the crack. kick.* is
# what a resume does to the checkpoint's state (the kink study's sideways kick of the path,
# torchfrac.config.KickConfig), not a setting of the run the checkpoint is of. init.seed_max_cycles only caps a
# stage of the start's relaxation, which a resumed run does not redo (its state comes from the checkpoint).
RESUMABLE_PREFIXES = ("output.", "time.", "solver.", "diagnostics.", "material.void_quench",
                      "geometry.sponge_strength", "kick.", "init.seed_max_cycles", "resume")


def config_diff(old: dict[str, Any], new: dict[str, Any]) -> list[str]:
    """Keys (dotted) whose values differ between two plain config dicts and may not change on resume."""
    a, b = flatten(old), flatten(new)
    keys = sorted(set(a) | set(b))
    return [k for k in keys if a.get(k, "<absent>") != b.get(k, "<absent>") and not k.startswith(RESUMABLE_PREFIXES)]


def check_resume(ck: dict[str, Any], cfg: Any) -> None:
    """ConfigError naming every key (with both values) in which the config ``cfg`` (a DictConfig) differs from
    the checkpoint's beyond :data:`RESUMABLE_PREFIXES`."""
    from omegaconf import OmegaConf

    old = OmegaConf.to_container(OmegaConf.create(ck["config_yaml"]), resolve=True)
    new = OmegaConf.to_container(cfg, resolve=True)
    diff = config_diff(old, new)
    if diff:
        flat_old, flat_new = flatten(old), flatten(new)
        detail = "; ".join(f"{k}: checkpoint {flat_old.get(k, '<absent>')!r}, now {flat_new.get(k, '<absent>')!r}"
                           for k in diff)
        raise ConfigError(f"resume={cfg.resume!r}: the checkpoint was written with a different config "
                          f"({detail}); only output.*, time.*, solver.*, diagnostics.* keys and "
                          "material.void_quench, geometry.sponge_strength and kick.* may change on resume")
