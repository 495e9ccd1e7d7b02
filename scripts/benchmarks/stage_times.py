"""Where the Inductor staged step's time goes (solver.cpu_kernel=inductor, and CUDA): ms per stage of torchfrac.kernels.staged.

    python scripts/benchmarks/stage_times.py [--size 512] [--batch 1] [--dtype float32] [--device cpu]

Each of the nine compiled stages is wrapped in a timer (with a device sync
around it) and the real pipeline (``staged.run_stages``) runs ``--steps`` steps on
the benchmark's random state (scripts/benchmarks/bench.py); the table gives the mean
time per stage and step and its share of the sum. The syncs make the sum a
little larger than an untimed step (scripts/benchmarks/bench.py).
"""

from __future__ import annotations

import argparse
import time

import torch
from bench import DT, parse_size, random_case, sync, to  # the sibling script (its folder is on sys.path when run)

from torchfrac.kernels import staged

WHAT = {
    "n_half": "phi predictor (rate-limited half step)",
    "c_phi_half": "g, g' of the predicted phi; its edge differences",
    "n_drift": "mass, first half kick, drift",
    "c_strain": "edge differences of u', 4 neo-Hookean triangles: W and the 8 edge stresses; phi drive",
    "n_phi": "phi step",
    "c_phi": "g, g' of phi'; its edge differences",
    "n_kick": "force (g-weighted edge divergence), second half kick, void quench, velocity",
    "c_drive": "phi drive at the new state",
    "n_rate": "phi-rate at the new state, dissipation",
}


class _Timed:
    """The compiled stages, each call timed (device-synced) into ``self.t[name]``."""

    def __init__(self, compiled, device):
        self.t = dict.fromkeys(staged._Stages.NAMES, 0.0)
        for name in staged._Stages.NAMES:
            setattr(self, name, self._wrap(getattr(compiled, name), name, device))

    def _wrap(self, f, name, device):
        def timed(*a):
            sync(device)
            t0 = time.perf_counter()
            out = f(*a)
            sync(device)
            self.t[name] += time.perf_counter() - t0
            return out

        return timed


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--size", default="512", help="ny x nx nodes: 512 or 1430x4286")
    ap.add_argument("--batch", type=int, default=1)
    ap.add_argument("--dtype", default="float32", choices=("float32", "float64"))
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--threads", type=int, default=None, help="torch.set_num_threads")
    ap.add_argument("--steps", type=int, default=50)
    args = ap.parse_args(argv)
    if args.threads:
        torch.set_num_threads(args.threads)
    ny, nx = parse_size(args.size)
    m, s = to(*random_case(ny, nx, args.batch), getattr(torch, args.dtype), args.device)
    S = staged._Stages(m, DT)
    C = staged._Compiled(S)
    buf = S.buffers(s)
    for _ in range(3):  # compile and warm up
        s = staged.run_stages(C, s, buf)
    T = _Timed(C, args.device)
    for _ in range(args.steps):
        s = staged.run_stages(T, s, buf)
    total = sum(T.t.values())
    print(f"{ny}x{nx} nodes, B = {args.batch}, {args.dtype}, {args.device}, {torch.get_num_threads()} threads, "
          f"{args.steps} steps: {1e3 * total / args.steps:.2f} ms/step (sum of stages)\n")
    print("| stage | what | ms/step | share |")
    print("|---|---|---|---|")
    for name in sorted(T.t, key=T.t.get, reverse=True):
        print(f"| `{name}` | {WHAT[name]} | {1e3 * T.t[name] / args.steps:.2f} | {100 * T.t[name] / total:.0f}% |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
