#!/usr/bin/env bash
# GPU check (< 5 min on one GPU): correctness of every path on CUDA against eager float64 on the CPU
# (bench.py checks before it times), then the benchmark table. Without CUDA it says so, runs the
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
"$PY" - <<'PYEOF'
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
for dtype, tol in ((torch.float64, 1e-8), (torch.float32, 1e-3)):
    for mode in ("false", "true"):
        m, s = bench.to(m64, s64, dtype, "cuda")
        out = make_advance(m, bench.DT, mode, chunk=16)(s, 200)
        err = bench.rel_err(out, ref)
        print(f"cuda {dtype} compile={mode}: rel. err vs CPU float64 after 200 steps {err:.2e} "
              f"({'ok' if err <= tol else 'FAIL'})", flush=True)
        assert err <= tol
PYEOF
# float32 (the production dtype); each (size, batch) is one compile of the nine stages
"$PY" scripts/bench.py --device cuda --sizes 512,2048,1430x4286 --batches 1,16 --dtypes float32 --min-time 0.5 \
  --note "scripts/gpu_check.sh on CUDA." "$@"
