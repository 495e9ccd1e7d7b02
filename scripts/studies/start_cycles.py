"""V-cycles and seconds of a preset's start (its static relaxation, ``torchfrac.build.start``) in other strips
(docs/notes/full-size-start-relaxation.md).

    python scripts/studies/start_cycles.py fig4a material.ell0_over_xi=[1.45] geometry.H=150.15 geometry.W=150.15
    python scripts/studies/start_cycles.py fig4a material.ell0_over_xi=[0.29]      # the preset's own size

Each case builds the run of ``experiment=PRESET`` under the given overrides (one member: pass a one-element
list for a batch preset's swept key) and relaxes its start as the run would, on ``--threads`` threads
(default 1), with the progress lines of torchfrac.start_file every minute, writing its start file under
``--scratch``. Prints the nodes, the wall seconds, the relaxations of phi (``outer``) and the V-cycles: all of
them, those of the u relaxations alone (all less one per relaxation of phi) and those of the first u relaxation
(at the seed crack, capped at ``init.seed_max_cycles``) with the residual it reached.
"""

from __future__ import annotations

import argparse
import logging
import os
import tempfile
import time
from pathlib import Path


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("preset", help="an experiment preset, e.g. fig4a")
    ap.add_argument("overrides", nargs="*", help="Hydra overrides of the run")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--scratch", type=Path, default=None,
                    help="a fresh directory for the start file (default: a temporary one; a finished start left "
                         "there would be taken instead of relaxed)")
    a = ap.parse_args(argv)
    import torch

    import torchfrac
    from torchfrac import build, start_cache, start_file
    from torchfrac.config import resolve

    torch.set_num_threads(a.threads)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s")
    cfg = torchfrac.compose([f"experiment={a.preset}", *a.overrides, "output.progress=false", "output.plot=false",
                             "output.summary=false"])
    store = os.environ.pop(start_file.STORE_ENV, None)  # measure the relaxation, not the memo or the store
    start_cache.clear()
    try:
        with tempfile.TemporaryDirectory() as tmp:
            cfg.output.path = str((a.scratch or Path(tmp)) / "run.nc")
            built = build.build(resolve(cfg))
            t0 = time.perf_counter()
            info = build.start(built).relax_info
            wall = time.perf_counter() - t0
    finally:
        if store is not None:
            os.environ[start_file.STORE_ENV] = store
    outer, cycles = int(info.get("outer", 0)), int(info.get("cycles", 0))
    row = {"nodes": built.grid.nx * built.grid.ny, "seconds": round(wall, 1), "outer": outer, "cycles": cycles,
           "u_cycles": cycles - outer, "converged": bool(info.get("converged", True)),
           "residual": float(info.get("residual", float("nan"))), "seed_cycles": info.get("seed_cycles"),
           "seed_residual": info.get("seed_residual")}
    seed = ("" if row["seed_cycles"] is None else
            f"; the first u relaxation {row['seed_cycles']} V-cycles, to residual {row['seed_residual']:.2g}")
    print(f"{a.preset} {' '.join(a.overrides)}: {row['nodes']} nodes, {wall:.0f} s, {outer} relaxations of phi, "
          f"{cycles} V-cycles ({row['u_cycles']} in the u relaxations), converged {row['converged']}, "
          f"residual {row['residual']:.2g}{seed}")
    return row


if __name__ == "__main__":
    main()
