#!/usr/bin/env bash
# GPU check (< 5 min on one GPU): correctness of every path on CUDA against eager float64 on the CPU
# (bench.py checks before it times), a few configurations of the fused Triton kernel, then the
# benchmark table (eager, compiled = the staged Triton step, triton-fused). Exit status 1 if any
# check failed; the table is still written. Without CUDA it says so, runs the
# same check on the CPU at a tiny size and exits 0.
#   scripts/gpu_check.sh            (from the repository root; uses .venv/bin/python if present)
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-.venv/bin/python}
[ -x "$PY" ] || PY=python
export PYTHONPATH=.
if ! "$PY" -c 'import sys, torch; sys.exit(0 if torch.cuda.is_available() else 1)'; then
  echo "gpu_check: no CUDA device here; running the CPU smoke check instead"
  exec "$PY" scripts/bench.py --quick --sizes 33 --batches 1 --paths eager,staged-eager,compiled --no-write --min-time 0.01
fi
status=0
"$PY" - <<'PYEOF' || status=1
# CUDA vs CPU float64, including the CUDA-graph loop of make_advance, over 200 steps
import torch
from torchfrac.fast import make_advance
from torchfrac.stepper import step_fn
import importlib.util
spec = importlib.util.spec_from_file_location("bench", "scripts/bench.py"); bench = importlib.util.module_from_spec(spec)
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
# the fused Triton kernel in a few configurations (rows per chunk x strip width, warps), 2048^2 float32
# (a failure here, say a kernel that faults on this GPU, does not stop the table below)
"$PY" scripts/bench.py --device cuda --sizes 2048 --batches 1 --dtypes float32 --min-time 0.3 --no-write \
  --paths compiled,triton-fused,triton-fused@4x32w4,triton-fused@8x32w4,triton-fused@8x64w4,triton-fused@4x128w8 \
  || status=1
# float32 (the production dtype); each (size, batch) is one compile of the nine stages
TABLE=(--device cuda --sizes 512,2048,1430x4286 --batches 1,16 --dtypes float32 --min-time 0.5)
"$PY" scripts/bench.py "${TABLE[@]}" --paths eager,compiled,triton-fused --note "scripts/gpu_check.sh on CUDA." "$@" \
  || { status=1; "$PY" scripts/bench.py "${TABLE[@]}" --paths eager,compiled --note "scripts/gpu_check.sh on CUDA \
(the triton-fused path failed)." "$@"; }
exit $status
