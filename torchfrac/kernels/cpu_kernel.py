"""The fused CPU step: ``torchfrac/kernels/csrc/fused_step.cpp``, built once per machine and called through ctypes.

One call advances a whole batch ``n_steps`` steps. The kernel runs the nine
stages of :func:`torchfrac.kernels.staged.staged_step` in one sweep over each member's
rows (every intermediate row stays in a four-row ring in cache), so a step
reads the State once and writes the next one once (docs/performance.md).
Same scheme and, term by term, the same formulas as ``staged_step``; results
agree with ``step_fn`` to round-off (tests/test_cpu_kernel.py).

Also the relaxation's kernels on the same library: :func:`elastic` (the
elastic force and cell energies of one grid) and :func:`phase_flow`. The
library is built and loaded by :mod:`torchfrac.kernels.build` (its names
:func:`library`, :func:`available`, :func:`compiler`, :func:`cache_dir`,
``SOURCE`` and ``FLAGS`` are re-exported here). No torch headers, no Python
extension module: the kernels take raw pointers, and this module checks
every shape, dtype and layout before it passes them.
"""

from __future__ import annotations

import ctypes
import functools
from pathlib import Path

import torch

from torchfrac.kernels import build
from torchfrac.kernels.abi import (
    ABI,
    DV_ORDER,
    KERNEL_LAWS,
    fused_constants,
    fused_unsupported,
    law_constants,
    state_fields,
)
from torchfrac.kernels.build import FLAGS, SOURCE, available, cache_dir, compiler, library
from torchfrac.model import Model
from torchfrac.state import STATE_FIELDS, State

__all__ = ["ABI", "ELASTIC_LAWS", "FLAGS", "FUSED_NODES_PER_THREAD", "NODES_PER_THREAD", "SOURCE", "STREAM_MIN_BYTES",
           "TILE_COLUMNS", "FusedAdvance", "available", "cache_dir", "compiler", "elastic", "elastic_law",
           "fused_threads", "library", "phase_flow", "stream_min_bytes", "takes", "unsupported"]

ELASTIC_LAWS = KERNEL_LAWS
"""The strain-energy laws :func:`elastic` knows, with their kernel flag (torchfrac.materials.Law.kernel_id)."""


NODES_PER_THREAD = 32768
"""Fewest nodes per OpenMP thread in :func:`elastic` and :func:`phase_flow` (torch's own grain size for its
intra-op parallelism): a smaller call runs on one thread, since a fork-join per call costs more than it gains
there, and much more on a machine whose cores are busy with other processes."""


def _threads(work: int) -> int:
    return max(1, min(torch.get_num_threads(), work // NODES_PER_THREAD))


FUSED_NODES_PER_THREAD = 65536
"""Fewest member-nodes per thread of the fused step (:class:`FusedAdvance`): a smaller batch runs on fewer of
torch's threads. A step of a small grid takes ~0.1 ms and ends in a barrier, which costs little where every
thread has a core of its own and a scheduler time slice (ms) where another process keeps a core busy: the
default strip (18.7k nodes) stepped 50x slower on 2 threads than on 1 beside a one-thread job (8000 steps: 59.6 s
against 1.2 s, 2-core AMD EPYC VM, 2026-12-24). Above it (512^2 and up) two threads pay where the host gives
two cores (docs/performance.md). The fields do not depend on the thread count."""


def fused_threads(work: int) -> int:
    """Threads of a fused step over ``work`` member-nodes: torch's count, fewer below the grain."""
    return max(1, min(torch.get_num_threads(), work // FUSED_NODES_PER_THREAD))


def elastic(u: torch.Tensor, w: torch.Tensor | None, free: torch.Tensor | None, hx: float, hy: float, law: str,
            j_min: float, j_guard: float, need_force: bool = True, need_energy: bool = False
            ) -> tuple[torch.Tensor | None, torch.Tensor | None]:
    """The elastic force ``-dU/du`` (mu xi) on the free DOF and the cell means ``<W>_c`` of one grid, in one pass.

    ``u`` ``[B, 2, ny, nx]`` (xi), ``w`` the cell stiffness weights ``[B, 1, ny-1, nx-1]``, ``free`` ``[1 or B, 2,
    ny, nx]`` (both only used for the force), cell sizes ``hx, hy`` (xi): the same formulas as
    :meth:`torchfrac.relax.Level.force` and :func:`torchfrac.model.strain_energy` (one cell row at a time; equal
    to round-off, and the result does not depend on the thread count). Returns ``(force or None, W_c or None)``;
    CPU float32/float64 only.
    """
    if u.device.type != "cpu" or u.dtype not in (torch.float32, torch.float64):
        raise ValueError(f"the elastic kernel takes CPU float32/float64 tensors, not {u.device.type} {u.dtype}")
    B, _, ny, nx = u.shape
    uc = u.contiguous()
    force = Wc = None
    per_member = False
    wp = fp = None
    if need_force:
        if w is None or free is None:
            raise ValueError("the elastic force needs the cell weights w and the free mask")
        wc = w.to(u.dtype).expand(B, 1, ny - 1, nx - 1).contiguous()
        fc = free.to(u.dtype).contiguous()
        per_member = fc.shape[0] != 1
        if per_member:
            fc = fc.expand(B, 2, ny, nx).contiguous()
        force = torch.empty_like(uc)
        wp, fp = wc.data_ptr(), fc.data_ptr()
    if need_energy:
        Wc = torch.empty(B, 1, ny - 1, nx - 1, dtype=u.dtype)
    lib = build.library()
    fn = lib.torchfrac_elastic_f32 if u.dtype == torch.float32 else lib.torchfrac_elastic_f64
    iv = (ctypes.c_int64 * 6)(B, ny, nx, ELASTIC_LAWS[law], _threads(B * ny * nx), int(per_member))
    dv = (ctypes.c_double * 7)(float(hx), float(hy), *law_constants(j_min, j_guard).values())
    ptrs = [uc.data_ptr(), wp, fp, force.data_ptr() if force is not None else None,
            Wc.data_ptr() if Wc is not None else None]
    rc = fn(iv, dv, (ctypes.c_void_p * 5)(*ptrs))
    if rc != 0:
        raise RuntimeError(f"elastic CPU kernel refused its arguments (code {rc})")
    return force, Wc


def phase_flow(P: torch.Tensor, cap: torch.Tensor, Wb: torch.Tensor, A2: torch.Tensor, upd: torch.Tensor, dx: float,
               h: float, n_steps: int, keep: float) -> torch.Tensor:
    """``n_steps`` explicit steps of ``h`` of the phase field's gradient flow at fixed u inside a box (the loop of
    :func:`torchfrac.relax.phi_flow`, same formulas, equal to round-off): a new ``[B, 1, hb, wb]`` tensor.

    ``P``, ``cap`` ``[B, 1, hb, wb]``, ``Wb`` = <W>_c/(e_c/mu) - 1 of the box's cells ``[B, 1, hb-1, wb-1]``,
    ``A2`` twice the node area fractions ``[1, 1, hb, wb]``, ``upd`` the nodes that move (bool, broadcast to P).
    """
    B, _, hb, wb = P.shape
    out = P.contiguous().clone()
    args = [cap.to(P.dtype).expand_as(out).contiguous(), Wb.to(P.dtype).expand(B, 1, hb - 1, wb - 1).contiguous(),
            A2.to(P.dtype).reshape(hb, wb).contiguous(), upd.to(P.dtype).expand_as(out).contiguous()]
    lib = build.library()
    fn = lib.torchfrac_phase_flow_f32 if P.dtype == torch.float32 else lib.torchfrac_phase_flow_f64
    iv = (ctypes.c_int64 * 5)(B, hb, wb, int(n_steps), _threads(B * hb * wb * int(n_steps)))
    dv = (ctypes.c_double * 3)(float(dx), float(h), float(keep))
    rc = fn(iv, dv, (ctypes.c_void_p * 5)(out.data_ptr(), *[a.data_ptr() for a in args]))
    if rc != 0:
        raise RuntimeError(f"phase-flow CPU kernel refused its arguments (code {rc})")
    return out


def takes(*tensors: torch.Tensor) -> bool:
    """Whether :func:`elastic` and :func:`phase_flow` evaluate fields like ``tensors`` here: CPU float32/float64,
    the library built, and no gradient wanted (the kernels are not differentiable: autograd takes the torch
    formulas)."""
    if torch.is_grad_enabled() and any(t.requires_grad for t in tensors):
        return False
    return all(t.device.type == "cpu" and t.dtype in (torch.float32, torch.float64) for t in tensors) and build.available()


def elastic_law(name: str, u: torch.Tensor) -> bool:
    """Whether :func:`elastic` evaluates the law ``name`` on fields like ``u`` here (:func:`takes`)."""
    return name in ELASTIC_LAWS and takes(u)


def unsupported(model: Model) -> str | None:
    """Why ``model`` cannot run on the fused CPU step (None if it can)."""
    if model.device.type != "cpu":
        return f"device {model.device.type} (the fused step is CPU-only)"
    return fused_unsupported(model)


def _flat(x: torch.Tensor, dtype: torch.dtype) -> torch.Tensor:
    return x.detach().to(device="cpu", dtype=dtype).contiguous()


STREAM_MIN_BYTES: int | None = None
"""Where a step's State in and out (bytes) reach this, the fused step writes the next State with non-temporal
stores (no read-for-ownership of lines that would leave the cache before the next step reads them). None: the
size of the last-level cache (:func:`stream_min_bytes`). Same values either way; tests set 0 to cover the path."""


@functools.cache
def _llc_bytes() -> int:
    sizes = []
    for p in Path("/sys/devices/system/cpu/cpu0/cache").glob("index*"):
        try:
            txt = (p / "size").read_text().strip().upper()
            sizes.append(int(txt[:-1]) * {"K": 2**10, "M": 2**20, "G": 2**30}[txt[-1]] if txt[-1] in "KMG" else int(txt))
        except (OSError, ValueError, KeyError):
            continue
    return max(sizes) if sizes else 32 * 2**20


def stream_min_bytes() -> int:
    """The State size (bytes, in + out) from which the fused step streams its output (:data:`STREAM_MIN_BYTES`)."""
    return _llc_bytes() if STREAM_MIN_BYTES is None else STREAM_MIN_BYTES


TILE_COLUMNS: int | None = None
"""Own columns per column tile of the fused step (None: the kernel's default, 1536 in float32, so that the rings
of one tile stay in L2, and no tiles in float64; docs/performance.md). The sweep runs tile by tile, each with 4
recomputed halo columns on either side. Another tiling gives the same fields to round-off (a column's place in
the vector loops moves); tests set small tiles to cover the tile edges."""


class FusedAdvance:
    """``advance(state, n_steps) -> State`` on the fused CPU kernel, for one model and dt.

    Pure: the input State is not changed; the result owns new tensors (one
    scratch set of State buffers is kept between calls, so one object must
    not be called from two threads at once). Uses
    ``torch.get_num_threads()`` threads (fewer for a batch of less than :data:`FUSED_NODES_PER_THREAD`
    member-nodes per thread): a batch whose size is a multiple of
    that runs whole members per thread, otherwise each member is split in row
    bands (with recomputed halo rows).
    """

    compiled = True
    path = "fused"

    def __init__(self, model: Model, dt: float):
        why = unsupported(model)
        if why is not None:
            raise ValueError(f"the fused CPU step does not support {why}")
        self.lib = build.library()
        self.model, self.dt = model, float(dt)
        g, dt_ = model.grid, model.dtype
        self.fn = self.lib.torchfrac_fused_f32 if dt_ == torch.float32 else self.lib.torchfrac_fused_f64
        sc, mem = fused_constants(model, self.dt)
        self.dv = (ctypes.c_double * len(DV_ORDER))(*[sc[k] for k in DV_ORDER])
        wy = torch.full((g.ny,), 2.0, dtype=dt_)
        wy[0] = wy[-1] = 1.0
        wx = torch.full((g.nx,), 2.0, dtype=dt_)
        wx[0] = wx[-1] = 1.0
        # the per-node constants (free mask x/y, area, 0.5/area, constant mass) as their distinct rows and a row
        # index per node row: the same values, read from a few rows that stay in cache (a strip has 3)
        free = _flat(model.free, dt_)[0]
        area = _flat(model.area, dt_)[0, 0]
        per_node = [free[0], free[1], area, _flat(0.5 / model.area, dt_)[0, 0], _flat((g.dx**2) * model.area, dt_)[0, 0]]
        rows, crow = torch.unique(torch.cat(per_node, dim=1), dim=0, return_inverse=True)
        tab = [rows[:, k * g.nx:(k + 1) * g.nx].contiguous() for k in range(5)]
        self.n_rows = rows.shape[0]
        self.consts = [*(_flat(mem[k], dt_) for k in ("b2dt", "kin", "inv_ec", "rem_c")),
                       torch.cat(tab[:2]).contiguous(), *tab[2:], wy, wx, crow.to(torch.int64).contiguous()]
        self.iv_tail = (int(model.mass == "degraded"), int(model.quenches), KERNEL_LAWS[model.elasticity],
                        self.n_rows)
        self._spare: list[torch.Tensor] | None = None

    def __call__(self, s: State, n_steps: int) -> State:
        n = int(n_steps)
        if n < 0:
            raise ValueError(f"n_steps={n} < 0")
        if n == 0:
            return s
        src = state_fields(self.model, s)
        # the steps alternate between two output sets; the result ends in A for odd n, in Bo for even n.
        # The other set is scratch: kept for the next call (fresh pages cost a page fault and zeroing each)
        spare, self._spare = self._spare, None
        if spare is None or any(x.shape != y.shape for x, y in zip(spare, src)):
            spare = [torch.empty_like(x) for x in src] if n > 1 else None
        fresh = [torch.empty_like(x) for x in src]
        A, Bo = (fresh, spare) if n % 2 == 1 else (spare, fresh)
        if n == 1:
            Bo = A
        nbytes = sum(x.numel() * x.element_size() for x in src)
        B, ny, nx = src[0].shape[0], self.model.grid.ny, self.model.grid.nx
        n_threads = fused_threads(B * ny * nx)
        iv = (ctypes.c_int64 * 11)(B, ny, nx, n, n_threads, *self.iv_tail, int(2 * nbytes >= stream_min_bytes()),
                                   int(TILE_COLUMNS or 0))
        tensors = [*self.consts, *src, *A, *Bo]
        ptr = (ctypes.c_void_p * len(tensors))(*[t.data_ptr() for t in tensors])
        rc = self.fn(iv, self.dv, ptr)
        if rc != 0:
            raise RuntimeError(f"fused CPU step refused its arguments (code {rc})")
        if spare is not None:
            self._spare = spare
        return State(**dict(zip(STATE_FIELDS, fresh)))
