"""Cost of the initial relaxation against the number of nodes (docs/notes/relaxation-multigrid.md; docs/numerics.md,
"Static relaxation").

    python scripts/studies/relax_scaling.py                       # the three strips of the table, multigrid
    python scripts/studies/relax_scaling.py --single 20k,180k     # also the single-grid PCG on those
    python scripts/studies/relax_scaling.py --preload 20k,180k    # also the preload start (u and phi relaxed)

Strips at G0/Gamma0 = 2.6, ell0/xi = 0.29, dx = 0.21, edge crack to 0.3 W, aspect W = 5 H (the default
strip is 2 H): 20k = the default strip (18,718 nodes), 180k = H 40.11 x W 200.13 (183,168), 1.5M =
H 113.19 x W 566.16 (1,456,380). Each relaxation starts from the uniform stretch and stops at relative
residual ``--tol`` (the u relaxation of the run) on the finest grid. Prints one row per case: nodes, grids
and iterations, seconds, microseconds per node. float64 on the CPU with ``--threads`` threads.
"""

from __future__ import annotations

import argparse
import time

import torch

from torchfrac.geometry import background_strain, ec_over_mu, free_mask, grid_from_lengths, seed_crack_phi, stretched_u
from torchfrac.model import make_model
from torchfrac.relax import relax, relax_joint

SIZES = {"20k": (20.37, 39.9), "180k": (40.11, 200.13), "1.5M": (113.19, 566.16)}


def case(H: float, W: float, G: float = 2.6, ell0: float = 0.29):
    grid = grid_from_lengths(H, W, 0.21)
    m = make_model(grid, [ec_over_mu(ell0)], [0.28], free=free_mask(grid, torch.float64, "cpu"))
    phi = torch.from_numpy(seed_crack_phi(grid, 0.3 * grid.W))[None, None].clone()
    return grid, m, phi


def main(argv: list[str] | None = None) -> list[dict]:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", default="20k,180k,1.5M")
    ap.add_argument("--single", default="", help="sizes also relaxed on a single grid (slow: N^1.5)")
    ap.add_argument("--preload", default="", help="sizes also started with init.start=preload at 0.9")
    ap.add_argument("--tol", type=float, default=1e-4)
    ap.add_argument("--coarsest", type=int, default=16)
    ap.add_argument("--smooth", type=int, default=5)
    ap.add_argument("--threads", type=int, default=2)
    a = ap.parse_args(argv)
    torch.set_num_threads(a.threads)
    rows = []
    print(f"{'strip':>6} {'nodes':>9} {'method':>10} {'work':>34} {'s':>8} {'us/node':>8}")
    todo = [(s, "multigrid") for s in a.sizes.split(",") if s]
    todo += [(s, "single") for s in a.single.split(",") if s]
    todo += [(s, "preload") for s in a.preload.split(",") if s]
    for size, method in todo:
        H, W = SIZES[size]
        grid, m, phi = case(H, W)
        n = grid.nx * grid.ny
        t0 = time.perf_counter()
        if method == "preload":
            eps = background_strain(0.9, 0.29, grid.H)
            _, _, info = relax_joint(m, stretched_u(grid, torch.tensor([eps], dtype=torch.float64)), phi, tol=a.tol)
            work = f"{info['outer']} outer, {info['cycles']} V-cycles"
        else:
            eps = background_strain(2.6, 0.29, grid.H)
            u0 = stretched_u(grid, torch.tensor([eps], dtype=torch.float64))
            _, info = relax(m, u0, phi, tol=a.tol, max_iter=20000, multigrid=method == "multigrid", coarsest=a.coarsest, smooth=a.smooth)
            work = (f"{info['cycles']} V-cycles, {info['iterations']} fine its" if method == "multigrid"
                    else f"{info['iterations']} PCG its")
        secs = time.perf_counter() - t0
        rows.append({"size": size, "nodes": n, "method": method, "seconds": secs, "us_per_node": secs / n * 1e6,
                     "residual": info["residual"]})
        print(f"{size:>6} {n:>9} {method:>10} {work:>34} {secs:8.1f} {secs / n * 1e6:8.1f}", flush=True)
    return rows


if __name__ == "__main__":
    main()
