"""Build the fused Triton step ahead of time for a CUDA architecture and report its resources (no GPU needed).

    python scripts/benchmarks/triton_aot.py                    # sm_90 (H100), the default configuration
    python scripts/benchmarks/triton_aot.py --sweep            # several CH x BW x num_warps

For each configuration (rows per chunk CH, strip width BW, warps) it prints
registers per thread, local-memory (spill) bytes, shared memory, the CTAs
per SM the registers allow (65536 registers, 2048 threads per SM on sm_90),
and the owned fraction of the computed nodes (halo overhead). Resources come
from ``cuobjdump --dump-resource-usage`` of the cubin Triton built, using the
tools shipped with Triton. This says whether a configuration spills or
starves occupancy; only a GPU can say which is fastest (scripts/benchmarks/gpu_check.sh).
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
import time

import torch
import triton

from torchfrac.kernels import triton_kernel as tk


def resources(cubin: bytes) -> dict[str, int]:
    tool = os.path.join(os.path.dirname(triton.__file__), "backends", "nvidia", "bin", "cuobjdump")
    with tempfile.NamedTemporaryFile(suffix=".cubin") as f:
        f.write(cubin)
        f.flush()
        out = subprocess.run([tool, "--dump-resource-usage", f.name], capture_output=True, text=True,
                             check=True).stdout
    return {k: int(v) for k, v in re.findall(r"(REG|SHARED|LOCAL|STACK):(\d+)", out)}


def report(arch: int, dtype: torch.dtype, CH: int, BW: int, warps: int, band: int = 128) -> dict:
    t0 = time.perf_counter()
    k = tk.compile_for(arch, dtype, CH=CH, BW=BW, num_warps=warps)
    r = resources(k.asm["cubin"])
    threads = 32 * warps
    r["ctas_per_sm"] = min(65536 // (max(r["REG"], 1) * threads), 2048 // threads, 32)
    r["owned"] = (BW - 8) / BW * band / (band + 8)
    r["bars"] = k.asm["ptx"].count("bar.sync")
    r["build_s"] = time.perf_counter() - t0
    return r


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--arch", type=int, default=90, help="compute capability x 10 (90: H100/H200)")
    ap.add_argument("--dtype", default="float32", choices=["float32", "float64"])
    ap.add_argument("--sweep", action="store_true", help="CH in 4, 8, 16; BW in 32, 64, 128; 4 and 8 warps")
    args = ap.parse_args(argv)
    dtype = getattr(torch, args.dtype)
    d = tk.DEFAULTS
    configs = ([(c, b, w) for c in (4, 8, 16) for b in (32, 64, 128) for w in (4, 8)] if args.sweep
               else [(d["CH"], d["BW"], d["num_warps"])])
    print(f"fused Triton step, sm_{args.arch}, {args.dtype} (triton {triton.__version__})")
    print("| CH | BW | warps | registers | spill (local) B | shared B | CTAs/SM | warps/SM | owned | build s |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for CH, BW, w in configs:
        if CH * BW < 32 * w:
            continue
        r = report(args.arch, dtype, CH, BW, w)
        print(f"| {CH} | {BW} | {w} | {r['REG']} | {r['LOCAL']} | {r['SHARED']} | {r['ctas_per_sm']} | "
              f"{r['ctas_per_sm'] * w} | {r['owned']:.2f} | {r['build_s']:.1f} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
