"""Benchmark of the full step (all terms): cell-updates/s of each path, against the bandwidth floor.

    python scripts/benchmarks/bench.py                    # CPU: 128^2..512^2, B = 1, 4, 16, fp32+fp64
    python scripts/benchmarks/bench.py --quick --no-write # smoke test (tiny, correctness + a short timing)
    python scripts/benchmarks/bench.py --device cuda --sizes 512,1024,2048,1430x4286

Cell-updates/s = members x nodes x steps / s. Before timing, every path is
checked against the eager float64 path on a fresh random state (small random
strain and momentum, phi in [0.5, 1] with a seed crack down to 0): relative
error max|a - b| / max|b| over u, p, phi, force, rate, strain after a few
steps; a path that disagrees is not timed.

Paths: ``eager`` (step_fn), ``compiled`` (what a run uses: the fused C++
kernel on CPU, Triton + CUDA graph on CUDA), ``inductor`` (CPU: the nine
torch.compile'd stages), ``triton-fused`` (CUDA: the fused Triton kernel,
``solver.cuda_kernel=fused``; ``triton-fused@CHxBWwW`` in another
configuration of rows per chunk, strip width and warps), and the variants
of make_paths.

Bandwidth floor: one step must read the State and write the new one. State
holds u[2], p[2], phi[1], force[2], rate[1] per node and strain[1] per cell
(~ per node): 9 words in and 9 out, 18 words per node (72 B in float32). The
cached force/rate/strain could be recomputed from (u, p, phi), which would
lower this to 10 words, but the step as specified returns them, so 18 is
the floor used here. Model constants (free mask, node areas: 3 words/node,
shared by the batch) are not counted. Bandwidth is measured in the same run
as a large tensor copy (bytes read + written).
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import os
import re
import sys
import time
from pathlib import Path

import torch

from torchfrac.geometry import ec_over_mu, free_mask, seed_crack_phi
from torchfrac.grid import Grid
from torchfrac.kernels.fast import compile_available, compiled_step, fused_usable, make_advance, staged_step, step_loop
from torchfrac.model import make_model
from torchfrac.progress import cpu_model
from torchfrac.state import State
from torchfrac.stepper import init_fn, step_fn

FLOOR_WORDS = 18
FIELDS = ("u", "p", "phi", "force", "rate", "strain")
DT = 0.005
BEGIN, END = "<!-- bench:begin -->", "<!-- bench:end -->"
TOL = {torch.float64: 1e-9, torch.float32: 1e-4}


def parse_size(s: str) -> tuple[int, int]:
    """``512`` (512 x 512 nodes) or ``1430x4286`` (ny x nx)."""
    if "x" in s:
        a, b = s.lower().split("x")
        return int(a), int(b)
    return int(s), int(s)


def random_case(ny: int, nx: int, B: int, seed: int = 0):
    """Model (float64, CPU) and a random physically reasonable state on an ny x nx node grid."""
    grid = Grid(nx=nx, ny=ny, dx=0.21)
    g = torch.Generator().manual_seed(seed)
    m = make_model(grid, [ec_over_mu(0.29)] * B, [0.28] * B, free=free_mask(grid, torch.float64, "cpu"))
    _, y = grid.coords()
    u = torch.zeros(B, 2, ny, nx, dtype=torch.float64)
    u[:, 1] = 0.02 * y.view(1, -1, 1) * (1.0 + 0.1 * torch.rand(B, 1, 1, generator=g, dtype=torch.float64))
    u = (u + 1e-3 * torch.randn(u.shape, generator=g, dtype=torch.float64)) * m.free
    p = 1e-4 * torch.randn(u.shape, generator=g, dtype=torch.float64)
    phi = torch.from_numpy(seed_crack_phi(grid, 0.5 * grid.W)).expand(B, 1, -1, -1).clone()
    phi = phi * (1.0 - 0.1 * torch.rand(phi.shape, generator=g, dtype=torch.float64))  # crack ~0, else in [0.9, 1]
    phi = torch.maximum(phi, torch.where(phi > 0.5, 0.5, 0.0))
    return m, init_fn(m, u, p, phi)


def to(m, s: State, dtype, device, stencil="conv"):
    grid = m.grid
    m2 = make_model(grid, m.ec.view(-1).tolist(), m.beta.view(-1).tolist(), free=m.free, dtype=dtype, device=device,
                    stencil=stencil, elasticity=m.elasticity, mass=m.mass)
    s2 = State(**{f.name: getattr(s, f.name).to(dtype=dtype, device=device) for f in dataclasses.fields(s)})
    return m2, s2


def make_paths(names):
    """name -> builder(model) -> advance(state, n_steps) -> state.

    ``compiled`` is ``make_advance(..., "true")``, what a run uses: the fused
    C++ kernel on CPU, Triton stages replayed in a CUDA graph on CUDA.
    ``inductor`` is the CPU alternative ``solver.cpu_kernel=inductor`` (the
    nine torch.compile'd stages; large batches in member groups); on CUDA it
    is the same as ``compiled`` and is skipped.
    """
    all_paths = {
        "eager": lambda m: step_loop(lambda s: step_fn(m, s, DT)),
        "eager-shift": None,  # built in run_case (needs the shift-stencil model)
        "staged-eager": lambda m: step_loop(lambda s: staged_step(m, s, DT)),
        "compiled": lambda m: make_advance(m, DT, "true"),
        "inductor": lambda m: make_advance(m, DT, "true", cpu_kernel="inductor"),
        "inductor-nogroups": lambda m: step_loop(compiled_step(m, DT, split=True)),
        "inductor-onegraph": lambda m: step_loop(compiled_step(m, DT, split=False)),
        "inductor-stepfn": lambda m: step_loop(torch.compile(lambda s: step_fn(m, s, DT), fullgraph=True,
                                                             dynamic=False)),
    }
    all_paths["triton-fused"] = lambda m: make_advance(m, DT, "true", cuda_kernel="fused")
    for n in names:  # triton-fused@CHxBWwW: the fused Triton kernel in another configuration (CUDA graph loop)
        cfg = re.fullmatch(r"triton-fused@(\d+)x(\d+)w(\d+)", n)
        if cfg:
            all_paths[n] = functools.partial(_fused_variant, *map(int, cfg.groups()))
    bad = [n for n in names if n not in all_paths]
    if bad:
        raise SystemExit(f"unknown path(s) {bad}; known: {list(all_paths)} and triton-fused@CHxBWwW")
    return {n: all_paths[n] for n in names}


def _fused_variant(CH: int, BW: int, warps: int, m):
    from torchfrac.kernels.loops import CudaGraphLoop
    from torchfrac.kernels.triton_kernel import FusedTritonStep

    return CudaGraphLoop(FusedTritonStep(m, DT, CH=CH, BW=BW, num_warps=warps), 16)


def sync(device):
    if torch.device(device).type == "cuda":
        torch.cuda.synchronize()


def bandwidth(device, nbytes: int = 256 * 2**20) -> float:
    """Bytes read + written per second of a large tensor copy."""
    a = torch.empty(nbytes // 4, dtype=torch.float32, device=device).uniform_()
    b = torch.empty_like(a)
    for _ in range(3):
        b.copy_(a)
    sync(device)
    best = float("inf")
    for _ in range(5):
        t = time.perf_counter()
        b.copy_(a)
        sync(device)
        best = min(best, time.perf_counter() - t)
    return 2 * nbytes / best


def rel_err(a: State, ref: State) -> float:
    e = 0.0
    for k in FIELDS:
        x, r = getattr(a, k).double().cpu(), getattr(ref, k).double().cpu()
        if not torch.isfinite(x).all():
            return float("inf")
        e = max(e, float((x - r).abs().max() / r.abs().max().clamp_min(1e-300)))
    return e


def time_steps(advance, s: State, device, min_time: float, max_steps: int, min_steps: int = 1) -> tuple[float, int]:
    """Seconds per step (best of a few repeats of a block of at least ``min_steps`` steps)."""
    n = max(1, min_steps)
    while True:  # size the block
        sync(device)
        t = time.perf_counter()
        s = advance(s, n)
        sync(device)
        dt = time.perf_counter() - t
        if dt >= min_time / 3 or n >= max_steps:
            break
        n = min(max_steps, max(n * 2, int(n * (min_time / 3) / max(dt, 1e-6))))
    best = dt / n
    for _ in range(2):
        sync(device)
        t = time.perf_counter()
        s = advance(s, n)
        sync(device)
        best = min(best, (time.perf_counter() - t) / n)
    return best, n


CHECK_MAX_CELLS = 2**24


def run_case(ny, nx, B, dtype, device, paths, bw, args, out_rows):
    nodes = ny * nx
    # correctness reference: eager float64 on the bench device; above CHECK_MAX_CELLS members x nodes the
    # check runs on a smaller batch of the same grid (a separate compile), the timing on the full batch
    Bc = B if B * nodes <= CHECK_MAX_CELLS else max(1, CHECK_MAX_CELLS // nodes)
    m64c, s64c = to(*random_case(ny, nx, Bc), torch.float64, device)
    ref = s64c
    for _ in range(args.check_steps):
        ref = step_fn(m64c, ref, DT)
    m64, s64 = (m64c, s64c) if Bc == B else random_case(ny, nx, B)
    floor_s = FLOOR_WORDS * torch.finfo(dtype).bits // 8 * B * nodes / bw
    eager_t = None
    for name, build in paths.items():
        if name == "inductor" and device.type == "cuda":
            continue  # the same path as "compiled" on CUDA
        if name.startswith("triton-fused") and device.type != "cuda":
            print(f"  {name}: CUDA only; skipped", flush=True)
            continue
        usable = (fused_usable(m64c) if device.type == "cpu" else False) or compile_available(device)
        if (name.startswith("inductor") and not compile_available(device)) or (name == "compiled" and not usable):
            print(f"  {name}: no fast path for {device} here; skipped", flush=True)
            continue
        stencil = "shift" if name in ("eager-shift", "inductor-stepfn") else "conv"
        mc, sc = to(m64c, s64c, dtype, device, stencil=stencil)
        adv = step_loop(lambda s, m=mc: step_fn(m, s, DT)) if name == "eager-shift" else build(mc)
        t0 = time.perf_counter()
        x = adv(sc, 1)
        sync(device)
        first = time.perf_counter() - t0
        x = adv(x, args.check_steps - 1)
        err = rel_err(x, ref)
        ok = err <= TOL[dtype]
        row = {"size": f"{ny}x{nx}", "B": B, "dtype": str(dtype).replace("torch.", ""), "device": str(device),
               "path": name, "err": err, "first": first}
        if not ok:
            print(f"  {name}: relative error {err:.2e} vs eager float64 exceeds {TOL[dtype]:.0e}: NOT TIMED", flush=True)
            row.update(t=float("nan"), cups=float("nan"), speedup=float("nan"), floor=float("nan"))
            out_rows.append(row)
            continue
        if Bc != B:
            m, x = to(m64, s64, dtype, device, stencil=stencil)
            adv = step_loop(lambda s, m=m: step_fn(m, s, DT)) if name == "eager-shift" else build(m)
            x = adv(x, 1)
        t, n = time_steps(adv, x, device, args.min_time, args.max_steps, args.min_steps)
        if name == "eager":
            eager_t = t
        row.update(t=t, cups=B * nodes / t, speedup=(eager_t / t) if eager_t else float("nan"), floor=floor_s / t)
        out_rows.append(row)
        print(f"  {name:18s} {t * 1e3:9.3f} ms/step  {row['cups'] / 1e6:8.2f} Mcell/s  x{row['speedup']:.2f} eager  "
              f"{100 * row['floor']:5.1f}% of floor  err {err:.1e}  first call {first:.2f} s ({n} steps/block)",
              flush=True)


def machine(device) -> str:
    s = (f"CPU {cpu_model()} ({os.cpu_count()} logical CPUs), torch {torch.__version__}, "
         f"{torch.get_num_threads()} threads")
    if torch.device(device).type == "cuda":
        s += f", GPU {torch.cuda.get_device_name()}"
    try:
        load = os.getloadavg()
        s += f", load average at start {load[0]:.2f}"
    except OSError:
        pass
    return s


def table(rows, desc: str, bw: float, note: str) -> str:
    lines = [f"Machine: {desc}. Copy bandwidth {bw / 1e9:.2f} GB/s (read + written). {note}", "",
             ("| grid (ny x nx) | B | dtype | device | path | ms/step | Mcell-updates/s | vs eager "
              "| % of bandwidth floor | rel. err vs eager fp64 | first call (s) |"),
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['size']} | {r['B']} | {r['dtype']} | {r['device']} | {r['path']} | {r['t'] * 1e3:.3f} | "
                     f"{r['cups'] / 1e6:.2f} | {r['speedup']:.2f} | {100 * r['floor']:.1f} | {r['err']:.1e} | "
                     f"{r['first']:.2f} |")
    return "\n".join(lines) + "\n"


def target_lines(rows) -> list[str]:
    """Issue 3's targets, for the cases of this run that they name (float32; the best fast path of each case)."""
    fast = [r for r in rows if r["dtype"] == "float32" and r["path"] not in ("eager", "eager-shift", "staged-eager")
            and r["t"] == r["t"]]

    def best(size, B, dev):
        cand = [r for r in fast if r["size"] == size and r["B"] == B and r["device"].startswith(dev)]
        return min(cand, key=lambda r: r["t"]) if cand else None

    out = []
    r = best("512x512", 1, "cpu")
    if r:
        out.append(f"CPU 512^2: {r['path']} {r['speedup']:.1f}x eager (target 5x), {100 * r['floor']:.1f} % of the "
                   f"floor (target 25 %): {'met' if r['speedup'] >= 5 and r['floor'] >= 0.25 else 'NOT met'}")
    r = best("2048x2048", 1, "cuda")
    if r:
        out.append(f"CUDA 2048^2: {r['path']} {100 * r['floor']:.1f} % of the HBM floor (target 50 %): "
                   f"{'met' if r['floor'] >= 0.5 else 'NOT met'}")
    r = best("1430x4286", 1, "cuda")
    if r:
        out.append(f"CUDA Fig. 2 grid 1430x4286: {r['path']} {r['cups']:.3g} cell-updates/s (target 2e10): "
                   f"{'met' if r['cups'] >= 2e10 else 'NOT met'}")
    for size in sorted({r["size"] for r in fast}):
        for dev in ("cpu", "cuda"):
            one, sixteen = best(size, 1, dev), best(size, 16, dev)
            if one and sixteen:
                ratio = (sixteen["t"] / 16) / one["t"]
                out.append(f"{dev} {size}: per-member cost B=16 / B=1 = {ratio:.3f} (target <= 1): "
                           f"{'met' if ratio <= 1.0 else 'NOT met'}")
    return out


def write_doc(path: Path, text: str) -> None:
    block = f"{BEGIN}\n{text}{END}"
    if path.exists():
        doc = path.read_text()
        if BEGIN in doc and END in doc:
            doc = doc[:doc.index(BEGIN)] + block + doc[doc.index(END) + len(END):]
        else:
            doc = doc.rstrip() + "\n\n" + block + "\n"
    else:
        doc = f"# Performance\n\n{block}\n"
    path.write_text(doc)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="tiny smoke test: 64^2, B = 1, 2, float32 + float64")
    ap.add_argument("--sizes", default=None, help="comma list of N (N x N nodes) or NYxNX")
    ap.add_argument("--batches", default=None, help="comma list of batch sizes")
    ap.add_argument("--dtypes", default="float32,float64")
    ap.add_argument("--max-nodes-float64", type=int, default=None,
                    help="skip float64 grids of more nodes than this (the eager float64 reference is slow)")
    ap.add_argument("--device", default="auto", help="auto | cpu | cuda")
    ap.add_argument("--paths", default="eager,compiled,inductor", help="comma list: eager, eager-shift, "
                    "staged-eager, compiled, inductor, inductor-nogroups, inductor-onegraph, inductor-stepfn, "
                    "triton-fused, triton-fused@CHxBWwW (CUDA)")
    ap.add_argument("--threads", type=int, default=None, help="torch.set_num_threads (default: torch's)")
    ap.add_argument("--min-time", type=float, default=None, help="seconds per timed block")
    ap.add_argument("--max-steps", type=int, default=2000)
    ap.add_argument("--min-steps", type=int, default=1,
                    help="at least this many steps per timed block (a grouped CPU batch joins its groups once per block)")
    ap.add_argument("--check-steps", type=int, default=3)
    ap.add_argument("--out", default=str(Path(__file__).resolve().parents[2] / "docs" / "performance.md"))
    ap.add_argument("--no-write", action="store_true", help="print only")
    ap.add_argument("--note", default="", help="free text put above the table")
    args = ap.parse_args(argv)
    if args.threads:
        torch.set_num_threads(args.threads)
    device = torch.device("cuda" if args.device == "auto" and torch.cuda.is_available() else
                          ("cpu" if args.device == "auto" else args.device))
    if device.type == "cuda" and not torch.cuda.is_available():
        print("--device cuda but CUDA is not available", file=sys.stderr)
        return 2
    sizes = [parse_size(x) for x in (args.sizes or ("64" if args.quick else "128,256,512")).split(",")]
    batches = [int(b) for b in (args.batches or ("1,2" if args.quick else "1,4,16")).split(",")]
    dtypes = [getattr(torch, d) for d in args.dtypes.split(",")]
    args.min_time = args.min_time or (0.05 if args.quick else 1.0)
    paths = make_paths(args.paths.split(","))
    bw = bandwidth(device, (16 if args.quick else 256) * 2**20)
    desc = machine(device)
    print(f"{desc}; copy bandwidth {bw / 1e9:.2f} GB/s", flush=True)
    rows: list[dict] = []
    for dtype in dtypes:
        for ny, nx in sizes:
            if dtype == torch.float64 and args.max_nodes_float64 and ny * nx > args.max_nodes_float64:
                print(f"{ny}x{nx} {dtype}: skipped (--max-nodes-float64 {args.max_nodes_float64})", flush=True)
                continue
            for B in batches:
                print(f"{ny}x{nx} B={B} {dtype} {device}", flush=True)
                run_case(ny, nx, B, dtype, device, paths, bw, args, rows)
    text = table(rows, desc, bw, args.note)
    print(text)
    for line in target_lines(rows):
        print("target: " + line)
    if not args.no_write:
        write_doc(Path(args.out), text)
        print(f"wrote {args.out}")
    bad = [r for r in rows if not r["err"] <= TOL[getattr(torch, r["dtype"])]]
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
