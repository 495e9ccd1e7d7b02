"""Progress feedback of a run: a tqdm bar on a terminal, log lines every 10 s otherwise; the hypervisor's steal
and the CPU model (the host facts a timing is reported with)."""

from __future__ import annotations

import logging
import platform
import sys
import time as _time
from pathlib import Path

import numpy as np

log = logging.getLogger("torchfrac")


class Progress:
    """tqdm bar on a terminal, log lines otherwise."""

    def __init__(self, t_end: float, enabled: bool, members: int, t0: float = 0.0):
        self.enabled = enabled
        self.t_end = t_end
        self.tty = sys.stderr.isatty()
        self.bar = None
        self.last_log = 0.0
        if enabled and self.tty:
            from tqdm import tqdm

            self.bar = tqdm(total=t_end, initial=t0, unit="tau", desc="torchfrac", leave=True,
                            bar_format="{desc}: {percentage:3.0f}%|{bar}| t={n:.1f}/{total:.1f} tau [{elapsed}<{remaining}] {postfix}")

    def update(self, t: float, tips: np.ndarray, speeds: np.ndarray) -> None:
        if not self.enabled:
            return
        info = " ".join(f"[{i}] x={x:.1f} v={v:.2f}" for i, (x, v) in enumerate(zip(tips[:4], speeds[:4])))
        if len(tips) > 4:
            info += f" ... ({len(tips)} members)"
        if self.bar is not None:
            self.bar.n = min(t, self.t_end)
            self.bar.set_postfix_str(info + " (x in xi, v in c_s)", refresh=True)
        elif _time.monotonic() - self.last_log > 10.0:
            self.last_log = _time.monotonic()
            log.info("t = %.1f / %.1f tau: %s (x in xi, v in c_s)", t, self.t_end, info)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def cpu_model(cpuinfo: str | Path = "/proc/cpuinfo") -> str:
    """The CPU's model name from ``cpuinfo`` (Linux), with its family and model numbers and its widest vector
    unit where cpuinfo gives them (a VM's name, e.g. "AMD EPYC", is the same for CPUs a generation apart whose
    speeds and round-off differ: "AMD EPYC (family 25 model 1, AVX2)" against "(family 26 model 2, AVX-512)");
    else ``platform.processor()`` or ``platform.machine()``."""
    fields: dict[str, str] = {}
    try:
        with open(cpuinfo) as f:
            for line in f:
                key, _, value = line.partition(":")
                key = key.strip()
                if not key:  # the first processor's block ends
                    break
                fields.setdefault(key, value.strip())
    except OSError:
        pass
    if "model name" not in fields:
        return platform.processor() or platform.machine()
    flags = set(fields.get("flags", "").split())
    details = [f"family {fields['cpu family']} model {fields['model']}"] if {"cpu family", "model"} <= fields.keys() else []
    details += ["AVX-512"] if "avx512f" in flags else ["AVX2"] if "avx2" in flags else []
    return fields["model name"] + (f" ({', '.join(details)})" if details else "")


def cpu_jiffies(stat: str | Path = "/proc/stat") -> tuple[int, int] | None:
    """(steal, total) CPU time of all CPUs since boot, in clock ticks, from the ``cpu`` line of ``stat``
    (Linux); None where it cannot be read."""
    try:
        with open(stat) as f:
            fields = f.readline().split()
    except OSError:
        return None
    if not fields or fields[0] != "cpu" or len(fields) < 9:
        return None
    ticks = [int(x) for x in fields[1:9]]  # user nice system idle iowait irq softirq steal (guest is in user)
    return ticks[7], sum(ticks)


class StealMeter:
    """The share of the machine's CPU time a hypervisor took for other guests (steal) since construction.

    On a shared VM it slows a run by about that share: wall times measured with 20 % steal are not those of
    the same machine without it. :meth:`fraction` is None off Linux (no ``/proc/stat``).
    """

    def __init__(self, stat: str | Path = "/proc/stat"):
        self.stat = stat
        self.start = cpu_jiffies(stat)

    def fraction(self) -> float | None:
        now = cpu_jiffies(self.stat)
        if self.start is None or now is None or now[1] <= self.start[1]:
            return None
        return (now[0] - self.start[0]) / (now[1] - self.start[1])
