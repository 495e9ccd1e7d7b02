#!/usr/bin/env bash
# GPU check (5-8 min on one GPU, mostly torch.compile of the staged step): correctness of every path on CUDA against eager float64 on the CPU
# (bench.py checks before it times), the benchmark table (eager, compiled = the staged Triton step,
# triton-fused), then other configurations of the fused Triton kernel. Exit status 1 if any check
# failed; the table is still written. Needs torch (and Triton) only, no Hydra/xarray/netCDF4.
# Without CUDA it says so, runs the same check on the CPU at a tiny size and exits 0.
#   scripts/benchmarks/gpu_check.sh            (from the repository root; uses .venv/bin/python if present)
#   device tool: run(command="bash scripts/benchmarks/gpu_check.sh", timeout_s=540): log + table come back in $OUT
set -euo pipefail
cd "$(dirname "$0")/../.."
PY=${PYTHON:-.venv/bin/python}
[ -x "$PY" ] || PY=python
export PYTHONPATH=. PYTHONUNBUFFERED=1
[ -n "${OUT:-}" ] && exec > >(tee -a "$OUT/gpu_check.log") 2>&1
if ! "$PY" -c 'import sys, torch; sys.exit(0 if torch.cuda.is_available() else 1)'; then
  echo "gpu_check: no CUDA device here; running the CPU smoke check instead"
  exec "$PY" scripts/benchmarks/bench.py --quick --sizes 33 --batches 1 --paths eager,staged-eager,compiled --no-write --min-time 0.01
fi
status=0
"$PY" - <<'PYEOF' || status=1
# CUDA vs CPU float64, including the CUDA-graph loop of make_advance, over 200 steps
import torch
from torchfrac.kernels.fast import make_advance
from torchfrac.stepper import step_fn
import importlib.util
spec = importlib.util.spec_from_file_location("bench", "scripts/benchmarks/bench.py"); bench = importlib.util.module_from_spec(spec)
spec.loader.exec_module(bench)
m64, s64 = bench.random_case(129, 257, 2)
ref = s64
for _ in range(200):
    ref = step_fn(m64, ref, bench.DT)
bad = []
for dtype, tol in ((torch.float64, 1e-8), (torch.float32, 1e-3)):
    for mode, kernel in (("false", "staged"), ("true", "staged"), ("true", "fused")):
        m, s = bench.to(m64, s64, dtype, "cuda")
        adv = make_advance(m, bench.DT, mode, chunk=16, cuda_kernel=kernel)
        out = adv(s, 200)
        err = bench.rel_err(out, ref)
        print(f"cuda {dtype} compile={mode} path={adv.path}: rel. err vs CPU float64 after 200 steps {err:.2e} "
              f"({'ok' if err <= tol else 'FAIL'})", flush=True)
        if not err <= tol:
            bad.append((dtype, mode, kernel))
assert not bad, bad
PYEOF
# float32 (the production dtype), largest grids first; each (size, batch) is one compile of the nine stages.
# With $OUT set (the device tool), the log and a copy of docs/performance.md with the new table go there.
DOC=docs/performance.md
if [ -n "${OUT:-}" ]; then cp docs/performance.md "$OUT/performance.md"; DOC="$OUT/performance.md"; fi
TABLE=(--device cuda --sizes 2048,1430x4286 --batches 1,16 --dtypes float32 --min-time 0.5 --out "$DOC")
"$PY" scripts/benchmarks/bench.py "${TABLE[@]}" --paths eager,compiled,triton-fused --note "scripts/benchmarks/gpu_check.sh on CUDA." "$@" \
  || { status=1; "$PY" scripts/benchmarks/bench.py "${TABLE[@]}" --paths eager,compiled --note "scripts/benchmarks/gpu_check.sh on CUDA \
(the triton-fused path failed)." "$@"; }
# the fused Triton kernel in other configurations (rows per chunk x strip width, warps), 2048^2 float32
"$PY" scripts/benchmarks/bench.py --device cuda --sizes 2048 --batches 1 --dtypes float32 --min-time 0.3 --no-write \
  --paths triton-fused,triton-fused@4x32w4,triton-fused@8x32w4,triton-fused@8x64w4,triton-fused@4x128w8 || status=1
# out-of-bounds or misaligned accesses of the fused kernel (compute-sanitizer memcheck, a tiny case)
if command -v compute-sanitizer >/dev/null; then
  compute-sanitizer --tool memcheck --error-exitcode 3 "$PY" -c '
import importlib.util, torch
from torchfrac.kernels.triton_kernel import FusedTritonStep
spec = importlib.util.spec_from_file_location("bench", "scripts/benchmarks/bench.py"); bench = importlib.util.module_from_spec(spec)
spec.loader.exec_module(bench)
m, s = bench.to(*bench.random_case(37, 45, 3), torch.float32, "cuda")
step = FusedTritonStep(m, bench.DT, band_rows=16)
for _ in range(3):
    s = step(s)
torch.cuda.synchronize(); print("memcheck case ran", step.n_items, "items")' || status=1
fi
exit $status
