"""Checkpoint size and write/read time for the default grid and the paper's Fig. 2 grid.

The checkpoint of a run holds the State fields of its grid (plus a few kB of
series and bookkeeping), so its cost depends only on the grid, batch and
dtype: this script builds a Simulation for the default grid (real state) and
a State of the Fig. 2 grid size (H = 300.09, W = 900.06, dx = 0.21: 1430 x
4287 nodes) without relaxing it, writes each with the same code the run
uses, and prints size and times.

    python scripts/studies/checkpoint_size.py [--dir /tmp/torchfrac-ck] [--batch 1]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import torch

from torchfrac.checkpoint import load_checkpoint, save_checkpoint
from torchfrac.geometry import grid_from_lengths
from torchfrac.simulation import STATE_FIELDS, Simulation


def _measure(name: str, payload: dict, path: Path, nodes: int, batch: int) -> None:
    _, secs, size = save_checkpoint(path, payload)
    t0 = time.perf_counter()
    load_checkpoint(path)
    read = time.perf_counter() - t0
    print(f"{name:>8}: {nodes:>10,d} nodes x {batch} member(s): {size / 1e6:9.2f} MB, write {secs:6.2f} s "
          f"({size / 1e6 / max(secs, 1e-9):7.1f} MB/s, fsync included), read {read:6.2f} s")
    path.unlink()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--dir", default=None, help="where to write the test checkpoints (default: a temporary dir)")
    ap.add_argument("--batch", type=int, default=1)
    ap.add_argument("--dtype", default="float32", choices=["float32", "float64"])
    args = ap.parse_args()
    out = Path(args.dir or tempfile.mkdtemp(prefix="torchfrac-ck-"))
    out.mkdir(parents=True, exist_ok=True)

    sim = Simulation.from_config({"output": {"progress": False}, "dtype": args.dtype,
                                  "load": {"G0_over_Gamma0": [2.6] * args.batch}})
    g = sim.grid
    _measure("default", sim.checkpoint_payload(), out / "default.pt", g.nx * g.ny, args.batch)

    big = grid_from_lengths(300.09, 900.06, 0.21)
    dtype = torch.float32 if args.dtype == "float32" else torch.float64
    B, ny, nx = args.batch, big.ny, big.nx
    shapes = {"u": (B, 2, ny, nx), "p": (B, 2, ny, nx), "phi": (B, 1, ny, nx), "force": (B, 2, ny, nx),
              "rate": (B, 1, ny, nx), "strain": (B, 1, ny - 1, nx - 1), "dissipated": (B,)}
    payload = sim.checkpoint_payload()
    payload["state"] = {k: torch.rand(shapes[k], dtype=dtype) for k in STATE_FIELDS}
    _measure("fig2", payload, out / "fig2.pt", nx * ny, B)


if __name__ == "__main__":
    main()
