"""Cases of the fused Triton step run in Triton's interpreter; ``python triton_interp_cases.py`` prints JSON.

Run by tests/test_triton_kernel.py in a subprocess with ``TRITON_INTERPRET=1``:
the variable must be set before Triton is first imported (Triton's own
library functions, ``tl.sum`` among them, are decorated at import), which a
pytest process that may already have imported Triton cannot guarantee.
Each case is one or two steps of the kernel on CPU tensors against step_fn,
reported as the largest relative error per State field.
"""

from __future__ import annotations

import dataclasses
import json
import os
import warnings

import numpy as np
import torch
from helpers import strip

from torchfrac.model import cell_weights, nodal_mass, void_mask
from torchfrac.state import STATE_FIELDS
from torchfrac.stepper import init_fn, step_fn

DT = 0.005


def rel(a, b) -> dict[str, float]:
    return {k: float((getattr(a, k) - getattr(b, k)).abs().max() / getattr(b, k).abs().max().clamp_min(1e-300))
            for k in STATE_FIELDS}


def void_case(G=(2.6, 3.2), H=2.52, W=3.15, dtype=torch.float64):
    """A small cracked strip (13 x 16 nodes) with a broken block (void nodes) and random momenta."""
    m, s, _ = strip(H=H, W=W, G=list(G), relax_u=False, dtype=dtype)
    phi = s.phi.clone()
    phi[..., 4:8, 3:9] = 0.0
    p = 1e-3 * torch.randn(s.p.shape, generator=torch.Generator().manual_seed(3), dtype=torch.float64).to(dtype)
    s = init_fn(m, s.u, p * m.free, phi)
    assert void_mask(m, nodal_mass(m, cell_weights(m, s.phi)[1])).any()
    return m, s


class BarrierLog:
    """Scratch reads and writes of an interpreted kernel, cut into epochs at each ``tl.debug_barrier``.

    On a GPU the threads of a program run concurrently between two barriers,
    so a scratch address that is written and also read (or written twice) in
    one epoch is a race, whatever order the interpreter ran them in. Programs
    run one after another here and own disjoint scratch, so their epochs
    never share addresses.
    """

    def __init__(self, lo: int, hi: int, itemsize: int):
        self.lo, self.hi, self.itemsize = lo, hi, itemsize
        self.epochs: list[tuple[list, list]] = [([], [])]

    def __enter__(self):
        from triton.runtime import interpreter as ip

        B = ip.InterpreterBuilder
        self._saved = (B.create_masked_load, B.create_masked_store, B.create_barrier)
        load, store, _ = self._saved
        log = self

        def masked_load(b, ptrs, mask, *a):
            log._add(0, ptrs.data, mask.data)
            return load(b, ptrs, mask, *a)

        def masked_store(b, ptrs, value, mask, *a):
            log._add(1, ptrs.data, mask.data)
            return store(b, ptrs, value, mask, *a)

        def barrier(b):
            log.epochs.append(([], []))

        B.create_masked_load, B.create_masked_store, B.create_barrier = masked_load, masked_store, barrier
        return self

    def __exit__(self, *exc):
        from triton.runtime import interpreter as ip

        B = ip.InterpreterBuilder
        B.create_masked_load, B.create_masked_store, B.create_barrier = self._saved

    def _add(self, kind: int, ptrs: np.ndarray, mask: np.ndarray) -> None:
        p = np.broadcast_to(ptrs, np.broadcast_shapes(ptrs.shape, mask.shape))[np.broadcast_to(mask, ptrs.shape)]
        p = p[(p >= self.lo) & (p < self.hi)]
        if p.size:
            self.epochs[-1][kind].append(p)

    def report(self) -> dict:
        races = reads = writes = 0
        for r, w in self.epochs:
            r = np.concatenate(r) if r else np.zeros(0, np.uint64)
            w = np.concatenate(w) if w else np.zeros(0, np.uint64)
            reads, writes = reads + r.size, writes + w.size
            uw = np.unique(w)
            races += int(uw.size != w.size) + int(np.intersect1d(uw, r).size)
        return {"epochs": len(self.epochs), "reads": reads, "writes": writes, "races": races}


def cases(tk) -> dict:
    out = {}
    # the barriers: no scratch address written and read (or written twice) between two of them
    m, s = void_case()
    step = tk.FusedTritonStep(m, DT, CH=4, BW=16, band_rows=7, programs=2)
    lo = step.scratch.data_ptr()
    with BarrierLog(lo, lo + step.scratch.numel() * step.scratch.element_size(), step.scratch.element_size()) as log:
        step(s)
    out["barriers"] = log.report()
    # two members, 2 bands x 2 strips = 8 items on 3 programs, void quench on: one step
    m, s = void_case()
    step = tk.FusedTritonStep(m, DT, CH=8, BW=16, band_rows=7, programs=3)
    ref = step_fn(m, s, DT)
    res = step(s)
    out["items"] = {"layout": [step.n_bands, step.n_strips, step.n_items, step.programs], "err": rel(res, ref),
                    "ddiss": (ref.dissipated - s.dissipated).tolist(),
                    "fresh": all(getattr(res, k) is not getattr(s, k) for k in STATE_FIELDS),
                    "input_kept": all(torch.equal(getattr(s, k), getattr(void_case()[1], k)) for k in STATE_FIELDS)}
    # each variant (law, mass, quench): one strip and band, chunks of 4 rows, one step
    for el, mass, quench in (("neo_hookean", "constant", False), ("linear", "degraded", True),
                             ("neo_hookean", "degraded", False)):
        m, s, _ = strip(H=2.52, W=4.2, G=[3.0], elasticity=el, mass=mass, relax_u=False)
        m = dataclasses.replace(m, void_quench=quench)
        p = 1e-3 * torch.randn(s.p.shape, generator=torch.Generator().manual_seed(1), dtype=s.p.dtype)
        s = init_fn(m, s.u, p * m.free, s.phi)
        step = tk.FusedTritonStep(m, DT, CH=4, BW=32)
        out[f"{el}-{mass}-{quench}"] = {"items": step.n_items, "err": rel(step(s), step_fn(m, s, DT))}
    # float32 kernel and float32 step_fn, both against the float64 reference
    m64, s64 = void_case(G=(3.0,))
    m, s = void_case(G=(3.0,), dtype=torch.float32)
    step = tk.FusedTritonStep(m, DT, CH=8, BW=32)
    ref = step_fn(m64, step_fn(m64, s64, DT), DT)
    out["float32"] = {"err": rel(step(step(s)), ref), "eager_err": rel(step_fn(m, step_fn(m, s, DT), DT), ref)}
    # a State that does not fit the model
    try:
        tk.FusedTritonStep(m, DT, CH=8, BW=32)(s.replace(phi=s.phi[..., :-1, :]))
        out["bad_state"] = None
    except ValueError as e:
        out["bad_state"] = str(e)
    return out


def main() -> None:
    if os.environ.get("TRITON_INTERPRET") != "1":
        raise SystemExit("run with TRITON_INTERPRET=1")
    from torchfrac.kernels import triton_kernel

    warnings.simplefilter("ignore", RuntimeWarning)  # halo nodes outside the grid divide by a zero mass
    with np.errstate(all="ignore"):
        print(json.dumps(cases(triton_kernel)))


if __name__ == "__main__":
    main()
