"""The writers of the run loop: snapshots at specified times, the crash-safe streams (``run.partial.nc`` and
``run.snapshots.partial.nc``, torchfrac.output.stream) after every sample, and the checkpointer on a tau and a
wall-clock schedule."""

from __future__ import annotations

import logging
import os
import shutil
from pathlib import Path
from typing import Any

import numpy as np
from omegaconf import OmegaConf

from torchfrac.callbacks.base import Callback, merge_states
from torchfrac.callbacks.sampler import sampled_names
from torchfrac.callbacks.schedules import (
    AnyOf,
    EverySample,
    SampleInterval,
    Schedule,
    SpecifiedTimes,
    TimeInterval,
    WallTimeInterval,
)
from torchfrac.checkpoint import FILENAME as CHECKPOINT_FILENAME
from torchfrac.checkpoint import save_checkpoint
from torchfrac.config import snapshot_schedule
from torchfrac.grid import cell_avg_T
from torchfrac.kernels import cell_energy
from torchfrac.recording import DIVERGED
from torchfrac.start_file import FILENAME as START_FILENAME

log = logging.getLogger("torchfrac")

Frame = tuple[float, dict[str, np.ndarray]]
"""A snapshot: its time (tau) and fields ``phi``, ``strain_energy`` (mu), ``ux``, ``uy`` (xi) [B, ny, nx] float32
(NaN for a diverged member) and ``window_offset`` [B] (xi)."""


def served_snapshots(frames: list[Frame], wanted: list[float], spacing: float) -> list[Frame] | None:
    """The snapshots that served the scheduled times ``wanted`` (tau), in order, each once; None if one is missing.

    A run takes a scheduled snapshot at the first sample at or after its time, and samples lie ``spacing`` apart
    (whole steps: 0.99925 tau for a 1 tau interval at dt = 0.00175), so a snapshot served time w if it lies in
    [w, w + spacing]; snapshots nothing scheduled (the end of a run) are left out."""
    served: list[Frame] = []
    for w in wanted:
        hit = next((s for s in frames if w - 1e-9 <= s[0] <= w + spacing + 1e-9), None)
        if hit is None:
            return None
        if not served or served[-1] is not hit:
            served.append(hit)
    return served


class Snapshots(Callback):
    """A snapshot at the first sample at or after each of ``times`` (one per sample), and one at the end of a
    complete run unless the last sample already has one (that one is not streamed: run.nc holds it).

    State: ``frames``, the snapshots so far. They are not in the checkpoint: a resumed run reads those up to the
    checkpoint back from the old run's complete or partial file beside it (:meth:`load_state_dict`)."""

    def __init__(self, times):
        self.schedule = SpecifiedTimes(times)
        self.frames: list[Frame] = []

    def __call__(self, sim: Any) -> None:
        self.take(sim)

    def take(self, sim: Any) -> None:
        """Keep a snapshot of ``sim.state`` at ``sim.t``: the nodal strain energy is the cell-mean <W>_c spread to
        the nodes (the transpose of the cell average over the node's area)."""
        s, model = sim.state, sim.model
        Wn = cell_avg_T(cell_energy(model, s.u), model.st) / model.area
        dead = sim.recorder.status == DIVERGED

        def host(x):
            a = x.detach().float().cpu().numpy()
            a[dead] = np.nan
            return a

        self.frames.append((sim.t, {"phi": host(s.phi[:, 0]), "strain_energy": host(Wn[:, 0]), "ux": host(s.u[:, 0]),
                                    "uy": host(s.u[:, 1]), "window_offset": sim.window_offset.copy()}))

    def finalize(self, sim: Any, complete: bool) -> None:
        if complete and (not self.frames or self.frames[-1][0] != sim.t):
            self.take(sim)

    def load_state_dict(self, ck: dict[str, Any]) -> None:
        """The snapshots at scheduled times up to the checkpoint's ``t``, from the old run's complete or partial
        file beside the checkpoint ``ck["path"]`` (a warning, and none, where they are not all there)."""
        from torchfrac.output.stream import partial_paths, read_snapshots

        t = float(ck["t"])
        old = OmegaConf.to_container(OmegaConf.create(ck["config_yaml"]), resolve=True)
        out = old["output"]
        wanted = snapshot_schedule(out["snapshot_times"], out.get("snapshot_interval"), t)
        self.frames = []
        if not wanted:
            return
        if out["path"] is None:
            log.warning("resume: the checkpoint's run had no output.path; snapshots before t = %.4g are lost", t)
            return
        final = Path(out["path"])
        if not final.is_absolute() and not final.exists():
            final = Path(ck["path"]).parent / final.name
        candidates = [final, partial_paths(final)[1]]
        old_dt = float(old["time"]["dt"])
        spacing = SampleInterval(float(out["interval"])).steps(old_dt) * old_dt
        for c in candidates:
            if c.exists():
                served = served_snapshots(read_snapshots(c, t), wanted, spacing)
                if served is not None:
                    self.frames = served
                    return
        log.warning("resume: the %d snapshot(s) at t = %g-%g tau before the checkpoint were not found in the old run's "
                    "files (%s); this run's files will not hold them (copies kept elsewhere are not affected)",
                    len(wanted), wanted[0], wanted[-1], ", ".join(str(c) for c in candidates))


class Streams(Callback):
    """The crash-safe streams beside ``output.path`` (inactive without one): every sample and every snapshot
    taken at a sample is appended (and synced) after it. Each ``run()`` opens them afresh and writes what the
    run holds so far first (a resumed run's samples from its checkpoint); :meth:`close` removes them once the
    complete file is written. No checkpoint state (the streams are rewritten from the recorder's series)."""

    def __init__(self, path: str | None):
        self.schedule = EverySample()
        self.path = path
        self.streams = None
        self.samples = 0
        self.frames = 0

    def active(self, sim: Any) -> bool:
        return self.streams is not None

    def initialize(self, sim: Any) -> None:
        from torchfrac.output.netcdf import SERIES_ATTRS
        from torchfrac.output.stream import RunStreams

        self.close(remove=False)
        if not self.path:
            return
        x, y = sim.grid.coords()
        self.streams = RunStreams(self.path, sim.member_coords(), x.numpy(), y.numpy(),
                                  OmegaConf.to_yaml(sim.cfg, resolve=True), SERIES_ATTRS,
                                  sampled_names(sim.geometry.two_tips),
                                  sim.run_attrs())
        self.samples = self.frames = 0
        self(sim)

    def __call__(self, sim: Any) -> None:
        """Append the samples and snapshots not yet streamed (each sample with the members' divergence and split
        record as known now)."""
        series, state = sim.recorder.series, sim.recorder.member_state()
        for i in range(self.samples, len(series.time)):
            self.streams.sample(series.time[i], {k: v[i] for k, v in series.rows.items()}, series.status[i], state)
        self.samples = len(series.time)
        frames = sim.snapshots.frames
        for t, fields in frames[self.frames:]:
            self.streams.snapshot(t, fields)
        self.frames = len(frames)

    def close(self, remove: bool) -> None:
        """Close the streams; ``remove``: delete them too (the complete file exists)."""
        if self.streams is not None:
            if remove:
                self.streams.remove()
            else:
                self.streams.close()
        self.streams = None


KEPT_CHECKPOINT = "checkpoint-t{t:g}.pt"
"""The name of a kept checkpoint beside ``checkpoint.pt`` (:class:`CheckpointKeeper`), ``t`` in tau."""
KEPT_CHECKPOINTS = "checkpoint-t*.pt"
"""The glob of the kept checkpoints."""


class CheckpointKeeper(Callback):
    """Keeps a checkpoint every ``interval`` tau beside ``output.path`` as ``checkpoint-tT.pt`` (T in tau), which
    the next one does not overwrite: a later run (a numerics check at another dt, a kink study) can start from
    a point of this one ahead of the event it studies without running it again. Inactive without ``interval``
    or ``output.path``. No checkpoint state of its own (a resumed run keeps from its own ``t`` on)."""

    def __init__(self, interval: float | None, output_path: str | None):
        self.schedule = TimeInterval(interval) if interval else Schedule()
        self.path = Path(output_path) if output_path and interval else None
        self.kept: list[Path] = []

    def active(self, sim: Any) -> bool:
        return self.path is not None

    def __call__(self, sim: Any) -> None:
        """Keep the checkpoint at ``sim.t``: a hard link to ``checkpoint.pt`` where the checkpointer (acting
        just before) wrote it at this time (the next write replaces that file by a rename, so the link keeps
        this one), else a checkpoint written for it."""
        dst = self.path.with_name(KEPT_CHECKPOINT.format(t=sim.t))
        last = sim.checkpointer.written[-1] if sim.checkpointer.written else None
        src = sim.checkpointer.path
        if last is not None and last["t"] == sim.t and src is not None and src.is_file():
            dst.unlink(missing_ok=True)
            try:
                os.link(src, dst)
            except OSError:
                shutil.copy2(src, dst)
        else:
            sim.save_checkpoint(dst)
        self.kept.append(dst)


class Checkpointer(Callback):
    """Writes the checkpoint (``checkpoint.pt`` beside ``output.path``; inactive without one) every ``interval``
    tau and at the first sample after each ``wall_interval`` seconds of wall time since the last checkpoint
    (either restarts both), and at the end of every run (also an interrupted one). None switches a cadence off.
    Its first write there removes the run's saved start (``start.pt``, torchfrac.start_file), which it supersedes.
    The checkpoint is assembled from the pieces the simulation's parts own (:meth:`payload`); ``written`` lists
    each write's time (tau), seconds and bytes. No checkpoint state of its own."""

    def __init__(self, interval: float | None, wall_interval: float | None, output_path: str | None):
        parts: list[Schedule] = []
        if interval:
            parts.append(TimeInterval(interval))
        if wall_interval:
            parts.append(WallTimeInterval(wall_interval))
        self.schedule = AnyOf(*parts)
        self.path = Path(output_path).with_name(CHECKPOINT_FILENAME) if output_path else None
        self.written: list[dict[str, float]] = []

    def active(self, sim: Any) -> bool:
        return self.path is not None

    def __call__(self, sim: Any) -> None:
        sim.save_checkpoint()  # through the simulation (which calls save), so a wrapper of it sees every write

    def finalize(self, sim: Any, complete: bool) -> None:
        if self.active(sim):
            sim.save_checkpoint()

    @staticmethod
    def payload(sim: Any) -> dict[str, Any]:
        """Everything a resumed run needs to continue bitwise (tensors, str, int, float only): the simulation's
        own piece (clock, State, RNG) and each part's (``sim.parts``: the sampler's recorder, the callbacks),
        merged section by section (torchfrac.checkpoint has the layout)."""
        return merge_states([sim.state_dict(), *(part.state_dict() for part in sim.parts)])

    def save(self, sim: Any, path: str | Path | None = None) -> Path:
        """Write the checkpoint to ``path`` (default: :attr:`path`) atomically; return where it went."""
        path = Path(path) if path is not None else self.path
        if path is None:
            raise ValueError("no checkpoint path: set output.path or pass a path")
        out, secs, size = save_checkpoint(path, self.payload(sim))
        self.written.append({"t": sim.t, "seconds": secs, "bytes": size})
        log.info("checkpoint at t = %.4g tau: %s (%.3g MB in %.2f s)", sim.t, out, size / 1e6, secs)
        if path == self.path:  # the run resumes from here now: its saved start (torchfrac.start_file) is done with
            path.with_name(START_FILENAME).unlink(missing_ok=True)
        return out
