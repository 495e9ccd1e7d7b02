"""How much the analysis' onset rule decides: the oscillation's onset, v_c, A_sat and lambda_sat of archived runs
under other thresholds than the default (torchfrac.analysis.oscillations: the first extremum from which
``min_half_cycles`` consecutive half-cycles are >= ``min_amplitude`` xi).

    python scripts/studies/onset_rule.py docs/reproduction/runs/figS2/base/job0/series.nc [...] \
        [--amplitudes 0.1 0.2 0.3] [--half-cycles 4 6] [--table onset_rule.md]

One row per run, member, threshold and half-cycle count (a Markdown table): onset_d (xi), the time the crack
reached it (tau), v_c (c_s), A_sat and lambda_sat (xi). The bursty full-size paths make the rule worth
measuring: W = 150 xi's 0.1-0.25 xi wiggle has no onset at the default 0.2 xi and one at 0.1
(docs/notes/onset-rule.md).
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from torchfrac.analysis.oscillations import oscillations
from torchfrac.output.collect import open_run


def rows(path: Path, amplitudes: Sequence[float], half_cycles: Sequence[int]) -> list[dict]:
    """The onset and saturation of every member of the run at ``path`` under each (threshold, half-cycles)."""
    out = []
    with open_run(path, load=True) as ds:
        t = np.asarray(ds["time"].values, dtype=np.float64)
        for amp in amplitudes:
            for hc in half_cycles:
                o = oscillations(ds, min_amplitude=amp, min_half_cycles=hc)
                for m in range(ds.sizes["member"]):
                    d = np.asarray(ds["d"].values[m], dtype=np.float64)
                    onset = float(o["onset_d"].values[m])
                    past = np.flatnonzero(np.isfinite(d) & (d >= onset)) if math.isfinite(onset) else []
                    out.append({"run": str(path), "member": m, "amplitude": amp, "half_cycles": hc,
                                "onset_d": onset, "t_onset": float(t[past[0]]) if len(past) else math.nan,
                                **{k: float(o[k].values[m]) for k in ("v_c", "amplitude_sat", "wavelength_sat")}})
    return out


def table(found: list[dict]) -> str:
    """The rows as a Markdown table, units in the header."""
    header = ("| run | member | threshold (xi) | half-cycles | onset_d (xi) | t (tau) | v_c (c_s) | A_sat (xi) | "
              "lambda_sat (xi) |")
    lines = [header, "|---|---|---|---|---|---|---|---|---|"]

    def f(x: float, fmt: str) -> str:
        return format(x, fmt) if math.isfinite(x) else "-"

    for r in found:
        lines.append(f"| {r['run']} | {r['member']} | {r['amplitude']:g} | {r['half_cycles']} | "
                     f"{f(r['onset_d'], '.0f')} | {f(r['t_onset'], '.0f')} | {f(r['v_c'], '.3f')} | "
                     f"{f(r['amplitude_sat'], '.2f')} | {f(r['wavelength_sat'], '.1f')} |")
    return "\n".join(lines) + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("runs", nargs="+", type=Path, help="run.nc or archived series.nc files")
    ap.add_argument("--amplitudes", nargs="+", type=float, default=[0.1, 0.2, 0.3],
                    help="onset thresholds min_amplitude (xi; the analysis' default 0.2)")
    ap.add_argument("--half-cycles", nargs="+", type=int, default=[4, 6],
                    help="consecutive half-cycles above the threshold (the analysis' default 4)")
    ap.add_argument("--table", type=Path, help="also write the table here")
    a = ap.parse_args(argv)
    missing = [p for p in a.runs if not p.is_file()]
    if missing:
        raise SystemExit(f"onset_rule: no such file: {', '.join(map(str, missing))}")
    text = table([r for p in a.runs for r in rows(p, a.amplitudes, a.half_cycles)])
    print(text, end="")
    if a.table:
        a.table.write_text(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
