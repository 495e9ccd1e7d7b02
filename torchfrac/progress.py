"""Progress feedback of a run: a tqdm bar on a terminal, log lines every 10 s otherwise."""

from __future__ import annotations

import logging
import sys
import time as _time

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
