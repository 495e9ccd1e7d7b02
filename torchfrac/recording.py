"""The host-side record of a run: sampled time series and member status.

A :class:`Recorder` receives, once per output interval, the per-member values a
:func:`~torchfrac.diagnostics.probe.probe` measured (numpy, material frame; the sampler,
torchfrac.callbacks.sampler, hands them over), keeps the path length and the status of every
member, and turns it all into the arrays of the NetCDF file (speeds and G are derived there). It
knows nothing of tensors or files: the snapshots and the streams are writers of the run loop
(torchfrac.callbacks.writers).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch

from torchfrac.derived import derive_series, split_record

RUNNING, ARRESTED, REACHED_END, DIVERGED, TIP_SPLIT = 0, 1, 2, 3, 4
STATUS_NAMES = ("running", "arrested", "reached_end", "diverged", "tip_split")

SPLIT_KEYS = ("lead_x", "lead_y", "fork_y")
"""Probe values not recorded as series (lead_y and fork_y decide a split's side and band)."""


@dataclass
class Series:
    """Time series collected at output intervals: ``time`` [T], ``rows[name]`` T arrays [B], ``status``."""

    time: list[float] = field(default_factory=list)
    rows: dict[str, list[np.ndarray]] = field(default_factory=dict)
    status: list[np.ndarray] = field(default_factory=list)

    def add(self, t: float, values: dict[str, np.ndarray], status: np.ndarray) -> None:
        self.time.append(t)
        for k, v in values.items():
            self.rows.setdefault(k, []).append(v)
        self.status.append(status.copy())


SPLIT_STATE = ("split_streak", "split_time", "split_d", "split_y", "split_side", "streak_time", "streak_d")
"""The recorder's split bookkeeping, per member, kept in checkpoints."""


def _f64(a) -> torch.Tensor:
    return torch.as_tensor(np.asarray(a, dtype=np.float64))


class Recorder:
    """Series and status bookkeeping of a batch of ``n`` members.

    Status per member: ``diverged`` (sticky, set by :meth:`mark_diverged`), ``tip_split`` (sticky: the
    probe's ``branches`` was 2 or more at ``split_samples`` consecutive samples), ``reached_end`` (sticky,
    when the caller says a tip is at the end), ``arrested`` (no tracked position moved more than
    ``2 dx`` in the last ``arrest_time`` tau), else ``running``. ``ended`` remembers a tip at the end
    whatever the status says.

    After a split the tracked tip follows one branch: the one that led (the side of the fork's y,
    ``fork_y``, that the most advanced point ``lead_y`` was on, the upper one on a tie) at the sample
    that confirmed the split; :meth:`band` gives the probe the rows of that side.
    """

    def __init__(self, n: int, dx: float, arrest_time: float, split_samples: int = 2):
        self.n = n
        self.dx = dx
        self.arrest_time = arrest_time
        self.split_samples = int(split_samples)
        self.split_streak = np.zeros(n, dtype=np.int64)
        self.split_time = np.full(n, np.nan)
        self.split_d = np.full(n, np.nan)
        self.split_y = np.full(n, np.nan)
        self.split_side = np.zeros(n, dtype=np.int64)
        self.streak_time = np.full(n, np.nan)
        self.streak_d = np.full(n, np.nan)
        self.ended = np.zeros(n, dtype=bool)
        self.series = Series()
        self.status = np.full(n, RUNNING, dtype=np.int8)
        self.diverged_time = np.full(n, np.nan)
        self.d = np.zeros(n)
        self.last_tip: tuple[np.ndarray, np.ndarray] | None = None
        self.last_move_t = np.zeros(n)
        self.last_move_x: np.ndarray | None = None

    # sampling -----------------------------------------------------------------------
    def mark_diverged(self, t: float, newly: np.ndarray) -> None:
        self.status[newly] = DIVERGED
        self.diverged_time[newly] = t

    def record(self, t: float, values: dict[str, np.ndarray], at_end: np.ndarray, track: np.ndarray
               ) -> dict[str, np.ndarray]:
        """Add one sample: ``values`` per member (material frame; must hold tip_x, tip_y), ``at_end`` [B] bool,
        ``track`` [B, k] positions whose motion tells running from arrested. Returns the recorded row."""
        tx, ty = values["tip_x"], values["tip_y"]
        if self.last_tip is not None:
            px, py = self.last_tip
            step = np.hypot(tx - px, ty - py)
            self.d = self.d + np.where(np.isfinite(step), step, 0.0)
        dead = self.status == DIVERGED
        self._update_split(t, values)
        vals = {"tip_x": tx, "tip_y": ty, "d": self.d.copy(), **{k: v for k, v in values.items()
                                                                  if k not in ("tip_x", "tip_y", *SPLIT_KEYS)}}
        vals = {k: np.where(dead, np.nan, np.asarray(v, dtype=np.float64)) for k, v in vals.items()}
        self._update_status(t, at_end, track)
        self.last_tip = (tx, ty)
        self.series.add(t, vals, self.status)
        return vals

    def member_state(self) -> dict[str, np.ndarray]:
        """Per member [B]: ``diverged_time`` and the split record (``split_time``, ``split_d``, ``split_y``,
        ``split_side``) as known now; NaN (0 for split_side) where it has not happened."""
        return {"diverged_time": self.diverged_time, "split_time": self.split_time, "split_d": self.split_d,
                "split_y": self.split_y, "split_side": self.split_side}

    def _update_split(self, t: float, values: dict[str, np.ndarray]) -> None:
        """Count consecutive samples with two or more branches; confirm a split after ``split_samples``."""
        if "branches" not in values:
            return
        live = (self.status != DIVERGED) & np.isnan(self.split_time)
        many = live & (np.nan_to_num(np.asarray(values["branches"], dtype=np.float64)) >= 2)
        first = many & (self.split_streak == 0)
        self.streak_time = np.where(first, t, self.streak_time)
        self.streak_d = np.where(first, self.d, self.streak_d)
        self.split_streak = np.where(many, self.split_streak + 1, 0)
        new = many & (self.split_streak >= self.split_samples)
        if not new.any():
            return
        fork = np.asarray(values["fork_y"], dtype=np.float64)
        lead = np.asarray(values["lead_y"], dtype=np.float64)
        self.split_time = np.where(new, self.streak_time, self.split_time)
        self.split_d = np.where(new, self.streak_d, self.split_d)
        self.split_y = np.where(new, fork, self.split_y)
        self.split_side = np.where(new, np.where(lead < fork, -1, 1), self.split_side)

    def band(self) -> tuple[np.ndarray, np.ndarray] | None:
        """Per member ``(y_lo, y_hi)`` (xi) of the branch the tracked tip follows; None while no member split."""
        if not (self.split_side != 0).any():
            return None
        up, down = self.split_side > 0, self.split_side < 0
        return np.where(up, self.split_y, -np.inf), np.where(down, self.split_y, np.inf)

    def _update_status(self, t: float, at_end: np.ndarray, track: np.ndarray) -> None:
        live = self.status != DIVERGED
        self.ended |= live & np.asarray(at_end, dtype=bool)
        track = np.asarray(track, dtype=np.float64).reshape(self.n, -1)
        if self.last_move_x is None or self.last_move_x.shape != track.shape:
            self.last_move_x = track.copy()
        moved = (np.abs(track - self.last_move_x) > 2 * self.dx).any(axis=1)
        self.last_move_x = np.where(moved[:, None], track, self.last_move_x)
        self.last_move_t = np.where(moved, t, self.last_move_t)
        split = live & np.isfinite(self.split_time)
        self.status[split] = TIP_SPLIT
        self.status[live & ~split & at_end] = REACHED_END
        still = live & ~split & ~at_end & (self.status != REACHED_END)
        arrested = (t - self.last_move_t) >= self.arrest_time
        self.status[still & arrested] = ARRESTED
        self.status[still & ~arrested] = RUNNING

    def speeds(self, beta: np.ndarray) -> np.ndarray:
        """Tip speed over the last interval (c_s), for progress lines."""
        t = self.series.time
        if len(t) < 2:
            return np.zeros(self.n)
        x, y = self.series.rows["tip_x"], self.series.rows["tip_y"]
        return np.hypot(x[-1] - x[-2], y[-1] - y[-2]) / (t[-1] - t[-2]) / beta

    # checkpoints --------------------------------------------------------------------
    def payload(self) -> tuple[dict, dict]:
        """(host bookkeeping, series) as tensors/str/int for a checkpoint."""
        n = self.n
        last_tip = self.last_tip if self.last_tip is not None else (np.full(n, np.nan),) * 2
        lmx = self.last_move_x if self.last_move_x is not None else np.full((n, 1), np.nan)
        host = {"status": torch.as_tensor(self.status.astype(np.int64)), "diverged_time": _f64(self.diverged_time),
                "d": _f64(self.d), "last_tip_x": _f64(last_tip[0]), "last_tip_y": _f64(last_tip[1]),
                "has_last_tip": self.last_tip is not None, "last_move_t": _f64(self.last_move_t),
                "last_move_x": _f64(lmx), "has_last_move_x": self.last_move_x is not None,
                "ended": torch.as_tensor(self.ended), **{k: torch.as_tensor(getattr(self, k).copy())
                                                          for k in SPLIT_STATE}}
        series = {"time": _f64(self.series.time),
                  "status": torch.as_tensor(np.array(self.series.status, dtype=np.int64).reshape(-1, n))}
        for k, rows in self.series.rows.items():
            series[k] = _f64(rows)
        return host, series

    def state_dict(self) -> dict:
        """The recorder's piece of a checkpoint: ``{"host": bookkeeping, "series": series}``
        (torchfrac.callbacks.base)."""
        host, series = self.payload()
        return {"host": host, "series": series}

    def load_state_dict(self, ck: dict) -> None:
        """Inverse of :meth:`state_dict`, from a loaded checkpoint."""
        self.restore(ck["host"], ck["series"])

    def restore(self, host: dict, series: dict) -> None:
        """Inverse of :meth:`payload`."""
        self.status = host["status"].numpy().astype(np.int8)
        self.diverged_time = host["diverged_time"].numpy().copy()
        self.d = host["d"].numpy().copy()
        self.last_tip = (host["last_tip_x"].numpy().copy(), host["last_tip_y"].numpy().copy()) \
            if host["has_last_tip"] else None
        self.last_move_t = host["last_move_t"].numpy().copy()
        self.last_move_x = host["last_move_x"].numpy().copy() if host["has_last_move_x"] else None
        self.ended = host["ended"].numpy().copy()
        for k in SPLIT_STATE:
            setattr(self, k, host[k].numpy().copy())
        self.series = Series(time=[float(x) for x in series["time"]],
                             status=[r for r in series["status"].numpy().astype(np.int8)])
        self.series.rows = {k: [r for r in v.numpy()] for k, v in series.items() if k not in ("time", "status")}

    # arrays for the dataset ---------------------------------------------------------
    def arrays(self, beta: np.ndarray) -> tuple[np.ndarray, dict[str, np.ndarray], np.ndarray]:
        """``(time [T], series {name: [B, T]}, status [B, T])`` with the derived series: speeds (c_s, central
        differences in time, one-sided at the ends), G, G_steady (Gamma_0) and the rest of
        :func:`torchfrac.derived.derive_series`."""
        t = np.asarray(self.series.time)
        s = derive_series(t, {k: np.stack(v, axis=1) for k, v in self.series.rows.items()}, beta)
        return t, s, np.stack(self.series.status, axis=1)


def run_record(rec: Recorder, beta: np.ndarray, frames: list[tuple[float, dict[str, np.ndarray]]], x: np.ndarray,
               y: np.ndarray, members: dict[str, np.ndarray], attrs: dict[str, object], config_yaml: str):
    """The :class:`~torchfrac.output.netcdf.RunRecord` of a run: the recorder's series (with the derived ones,
    beta: c_s per member) and member record, the snapshot ``frames`` on node coordinates x, y (xi), the member
    coordinates, global attributes and resolved config."""
    from torchfrac.output import RunRecord

    t, series, status = rec.arrays(beta)
    snaps = None
    if frames:
        snaps = {"time": np.array([f[0] for f in frames]), "x": x, "y": y}
        for k in ("phi", "strain_energy", "ux", "uy", "window_offset"):
            snaps[k] = np.stack([f[1][k] for f in frames])
    split = split_record(t, series["v"], rec.member_state())
    return RunRecord(time=t, members=members, series=series, status=status, diverged_time=rec.diverged_time,
                     split=split, snapshots=snaps, config_yaml=config_yaml, attrs=attrs)
