"""The staged step: :func:`torchfrac.stepper.step_fn` as nine single-stencil stages, and its torch.compile forms.

Why a staged step: compiling ``step_fn`` as written lets Inductor fuse the
whole step (eight chained 2x2 stencils, node -> cell -> node -> ...) into
one loop nest that recomputes neighbour values many times over (slower than
eager, docs/performance.md). :func:`staged_step` is the same discrete
scheme, term by term, split into nine stages, each a single stencil level
(a cell stage reads node fields at the four corners, a node stage reads cell
fields of the four surrounding cells); each stage is compiled on its own
(``fullgraph=True``, ``dynamic=False``, :func:`compiled_step`), so its
outputs are materialised and nothing is recomputed across stages. Cell
fields that node stages gather over are written into persistent buffers
with a ring of zeros, and the Laplacian of phi is taken from weighted edge
differences in such buffers, so no kernel needs bounds masks or clamped
indices (both defeat Inductor's C++ vectorisation). It differs from
``step_fn`` only by floating-point round-off (summation order), checked by
tests/test_fast.py, tests/test_backends.py and scripts/benchmarks/bench.py.

On CPU (Inductor's C++) batches of more than ``CPU_GROUP_NODES``
member-nodes run in member groups (:func:`cpu_groups`,
:func:`inductor_advance`); on CUDA the compiled stages are Triton kernels.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Callable

import torch

from torchfrac.kernels.loops import step_loop
from torchfrac.model import Model, dg_fn, g_fn, quench_void
from torchfrac.state import STATE_FIELDS, State
from torchfrac.stepper import limited_phi

# ----------------------------------------------------------------------------------------------
# stencil pieces as shifted slices (the kernels of grid.py, written out)

def _corners(x: torch.Tensor):
    """The four corner nodes (SW, SE, NW, NE) of every cell of a node field."""
    return x[..., :-1, :-1], x[..., :-1, 1:], x[..., 1:, :-1], x[..., 1:, 1:]


def _into(P: torch.Tensor, c: torch.Tensor) -> torch.Tensor:
    """Write a cell field into the interior of ``P`` ``[..., ny+1, nx+1]``, a buffer with a ring of zero cells.

    Cell stages hand the fields that node stages gather over in this form, so
    the gathers below are plain shifted slices. (``F.pad`` in the graph does the
    same but Inductor's C++ code for it, masked vector loads, ran 2x slower than
    this in-place write into a persistent buffer whose ring stays zero.)
    """
    P[..., 1:-1, 1:-1] = c
    return P


def _at(P: torch.Tensor, a: int, b: int) -> torch.Tensor:
    """Node-shaped view of a padded cell field: the cell that has node (j, i) as its corner (a, b)."""
    return P[..., (1 if a == 0 else 0):(None if a == 0 else -1), (1 if b == 0 else 0):(None if b == 0 else -1)]


def _avg_T(P: torch.Tensor) -> torch.Tensor:
    """``cell_avg_T`` of a padded cell field: each cell gives 1/4 of its value to each corner."""
    return 0.25 * ((_at(P, 0, 0) + _at(P, 0, 1)) + (_at(P, 1, 0) + _at(P, 1, 1)))


def _edges_into(Ph: torch.Tensor, Pv: torch.Tensor, phi: torch.Tensor, wy: torch.Tensor, wx: torch.Tensor):
    """Weighted edge differences of a node field into zero-ringed buffers (see :func:`_lap`)."""
    Ph[..., :, 1:-1] = wy * (phi[..., :, 1:] - phi[..., :, :-1])
    Pv[..., 1:-1, :] = wx * (phi[..., 1:, :] - phi[..., :-1, :])


def _lap(Ph: torch.Tensor, Pv: torch.Tensor, dx: float) -> torch.Tensor:
    """``-edge_div(edge_diff(phi))`` from :func:`_edges_into` buffers.

    It is the sum over a node's edges of (number of cells sharing the edge) x
    (difference along it) / dx^2: ``wy [ny, 1]`` counts the cells of a horizontal
    edge in row j (1 on the top and bottom rows, 2 inside), ``wx [nx]`` those of a
    vertical edge in column i. ``Ph`` ``[..., ny, nx+1]`` and ``Pv`` ``[..., ny+1, nx]``
    have zero first/last columns/rows, so the sums are plain slices.
    """
    return ((Ph[..., :, 1:] - Ph[..., :, :-1]) + (Pv[..., 1:, :] - Pv[..., :-1, :])) * (1.0 / dx**2)


# ----------------------------------------------------------------------------------------------
# the nine stages of one step (node stages N*, cell stages C*)

class _Stages:
    """The stages of :func:`staged_step` for one model and dt (constants closed over)."""

    def __init__(self, model: Model, dt: float):
        g = model.grid
        self.model = model
        self.dt = float(dt)
        self.dx = float(g.dx)
        self.b2dt = (0.5 * self.dt) * model.beta**2
        self.kin = 1.0 / (2.0 * model.ec * model.beta**2)
        self.inv_ec = 1.0 / model.ec
        self.eta = float(model.residual)
        self.degraded = model.mass == "degraded"
        dev, dt_ = model.device, model.dtype
        wy = torch.full((g.ny, 1), 2.0, dtype=dt_, device=dev)
        wy[0] = wy[-1] = 1.0
        wx = torch.full((g.nx,), 2.0, dtype=dt_, device=dev)
        wx[0] = wx[-1] = 1.0
        self.wy, self.wx = wy, wx
        self.half_inv_area = 0.5 / model.area
        self.const_mass = (g.dx**2) * model.area
        self.quench = model.quenches
        self.keep, self.keep_h = float(model.phi_keep), math.sqrt(float(model.phi_keep))

    # node: phi predictor
    def n_half(self, phi, rate):
        return limited_phi(phi, rate, 0.5 * self.dt, self.keep_h)

    # node -> cell: g and g' of the predicted phi*
    def c_phi_half(self, ph, Pgw, Ph, Pv):
        _edges_into(Ph, Pv, ph, self.wy, self.wx)
        a, b, c, d = _corners(ph)
        pc = 0.25 * (a + b + c + d)
        return _into(Pgw, g_fn(pc) + self.eta), dg_fn(pc)

    def _mass(self, gw):
        if self.degraded:
            return (self.dx**2) * _avg_T(gw)
        return self.const_mass

    # cell -> node: half kick and drift
    def n_drift(self, u, p, force, gw_h):
        p_h = p + self.b2dt * force
        v_h = p_h / self._mass(gw_h)
        return p_h, v_h, u + self.dt * v_h

    # node -> cell: strain energy and edge stress of u', phi-rate drive at the midpoint
    def c_strain(self, u1, v_h, strain, dg_h, Pq, Ps):
        """W(u') and the eight edge-stress components, each into its own zero-ringed buffer of ``Ps``.

        Eight separate outputs, not one 8-channel ``torch.cat``: Inductor's C++
        code for the cat stored the channels interleaved with scalar stores and
        transposed them afterwards (1.6x slower stage).
        """
        m = self.model
        inv = 1.0 / self.dx
        ux, uy = u1[:, 0:1], u1[:, 1:2]
        a, b, c, d = _corners(ux)
        xb, xt, xl, xr = (b - a) * inv, (d - c) * inv, (c - a) * inv, (d - b) * inv
        a, b, c, d = _corners(uy)
        yb, yt, yl, yr = (b - a) * inv, (d - c) * inv, (c - a) * inv, (d - b) * inv
        # triangles SW, SE, NW, NE: F11 = 1 + ux_x, F12 = ux_y, F21 = uy_x, F22 = 1 + uy_y
        tri = ((xb, xl, yb, yl), (xb, xr, yb, yr), (xt, xl, yt, yl), (xt, xr, yt, yr))
        Ws, Ps_ = [], []
        for f11, f12, f21, f22 in tri:
            W, P = m.material(1.0 + f11, f12, f21, 1.0 + f22, j_min=m.j_min, j_guard=m.j_guard)
            Ws.append(W)
            Ps_.append(P)
        W1 = 0.25 * (Ws[0] + Ws[1] + Ws[2] + Ws[3])
        sw, se, nw, ne = Ps_
        sig = (0.25 * (sw[0] + se[0]), 0.25 * (nw[0] + ne[0]), 0.25 * (sw[1] + nw[1]), 0.25 * (se[1] + ne[1]),
               0.25 * (sw[2] + se[2]), 0.25 * (nw[2] + ne[2]), 0.25 * (sw[3] + nw[3]), 0.25 * (se[3] + ne[3]))
        q = (0.5 * (strain + W1)) * self.inv_ec - 1.0
        if self.degraded:
            v2 = (v_h * v_h).sum(dim=1, keepdim=True)
            a, b, c, d = _corners(v2)
            q = q - self.kin * (0.25 * (a + b + c + d))
        return W1, tuple(_into(P, s) for P, s in zip(Ps, sig)), _into(Pq, dg_h * q)

    # cell -> node: phi step
    def n_phi(self, phi, Ph, Pv, q_m):
        r = (_lap(Ph, Pv, self.dx) - _avg_T(q_m)) * self.half_inv_area
        return limited_phi(phi, r, self.dt, self.keep)

    # node -> cell: g and g' of phi'
    def c_phi(self, phi1, Pgw, Ph, Pv):
        _edges_into(Ph, Pv, phi1, self.wy, self.wx)
        a, b, c, d = _corners(phi1)
        pc = 0.25 * (a + b + c + d)
        return _into(Pgw, g_fn(pc) + self.eta), dg_fn(pc)

    # cell -> node: force, second half kick (and void quench), velocity
    def n_kick(self, p_h, Ps, gw1):
        # edge_div of (g + eta) sig: corner (a, b) of a cell gets the kernel taps k[a][b] of its
        # edges (bottom e0: -1 at (0,0), +1 at (0,1); top e1: -1 (1,0), +1 (1,1); left e2: -1 (0,0),
        # +1 (1,0); right e3: -1 (0,1), +1 (1,1)); the g weight is applied here, per cell, not
        # stored as an eight-component weighted stress
        gw = {(a, b): _at(gw1, a, b) for a in (0, 1) for b in (0, 1)}
        comps = []
        for k in (0, 4):
            def e(j, a, b, k=k):
                return gw[a, b] * _at(Ps[k + j], a, b)

            comps.append(((-e(0, 0, 0) - e(2, 0, 0)) + (e(0, 0, 1) - e(3, 0, 1)))
                         + ((e(2, 1, 0) - e(1, 1, 0)) + (e(1, 1, 1) + e(3, 1, 1))))
        # stack of [B, ny, nx] rather than cat of [B, 1, ny, nx]: Inductor laid the cat out channel-interleaved
        # (size-1 channel strides are ambiguous) and transposed it in an extra pass
        f1 = (-self.dx * torch.stack([c[:, 0] for c in comps], dim=1)) * self.model.free
        p1 = p_h + self.b2dt * f1
        M1 = self._mass(gw1)
        if not self.quench:
            return f1, p1, p1 / M1, None
        p1, removed = quench_void(self.model, p1, M1)
        return f1, p1, p1 / M1, removed

    # node -> cell: phi-rate drive at the new state
    def c_drive(self, v1, W1, dg1, Pq):
        q = W1 * self.inv_ec - 1.0
        if self.degraded:
            v2 = (v1 * v1).sum(dim=1, keepdim=True)
            a, b, c, d = _corners(v2)
            q = q - self.kin * (0.25 * (a + b + c + d))
        return _into(Pq, dg1 * q)

    # cell -> node: phi-rate at the new state, dissipation of the step
    def n_rate(self, phi1, q1, phi, Ph, Pv):
        r1 = (_lap(Ph, Pv, self.dx) - _avg_T(q1)) * self.half_inv_area
        dphi = phi1 - phi
        ddiss = (2.0 * self.dx**2 / self.dt) * (self.model.area * dphi * dphi).sum(dim=(1, 2, 3))
        return r1, ddiss

    def buffers(self, s: State):
        """Persistent padded cell buffers (zero ring) for a batch of this shape.

        ``(Pgw, Pq, Ps, Ph, Pv)``: g + eta, the phi drive, the eight edge-stress
        components (a tuple), and the two weighted edge differences of phi.
        """
        b, _, ny, nx = s.phi.shape
        key = (b, s.phi.dtype, s.phi.device)
        if getattr(self, "_buf_key", None) != key:
            z = s.phi.new_zeros
            self._buf = (z(b, 1, ny + 1, nx + 1), z(b, 1, ny + 1, nx + 1),
                         tuple(z(b, 1, ny + 1, nx + 1) for _ in range(8)), z(b, 1, ny, nx + 1), z(b, 1, ny + 1, nx))
            self._buf_key = key
        return self._buf

    NAMES = ("n_half", "c_phi_half", "n_drift", "c_strain", "n_phi", "c_phi", "n_kick", "c_drive", "n_rate")


def run_stages(S, s: State, buffers) -> State:
    """The nine stages of ``staged_step`` on ``S`` (a ``_Stages`` or its compiled twin) with its scratch
    ``buffers``: one step (public for scripts/benchmarks/stage_times.py, which times each stage)."""
    Pgw, Pq, Ps, Ph, Pv = buffers
    ph = S.n_half(s.phi, s.rate)
    gw_h, dg_h = S.c_phi_half(ph, Pgw, Ph, Pv)
    p_h, v_h, u1 = S.n_drift(s.u, s.p, s.force, gw_h)
    W1, sig, q_m = S.c_strain(u1, v_h, s.strain, dg_h, Pq, Ps)
    phi1 = S.n_phi(s.phi, Ph, Pv, q_m)
    gw1, dg1 = S.c_phi(phi1, Pgw, Ph, Pv)
    f1, p1, v1, removed = S.n_kick(p_h, sig, gw1)
    q1 = S.c_drive(v1, W1, dg1, Pq)
    r1, ddiss = S.n_rate(phi1, q1, s.phi, Ph, Pv)
    diss = s.dissipated + ddiss if removed is None else s.dissipated + ddiss + removed
    return State(u=u1, p=p1, phi=phi1, force=f1, rate=r1, strain=W1, dissipated=diss)


def staged_step(model: Model, s: State, dt: float) -> State:
    """``step_fn`` as nine single-stencil stages (eager; same scheme, round-off apart)."""
    S = _Stages(model, dt)
    return run_stages(S, s, S.buffers(s))


RECOMPILE_LIMIT = 1024


class _Compiled:
    """Each stage of :class:`_Stages` compiled on its own (``fullgraph=True``, ``dynamic=False``)."""

    def __init__(self, stages: _Stages, **compile_kw):
        # Each stage is a method of _Stages, so every model (and grid shape) of a process adds one compiled
        # entry to the same code object; the default limit (8) would end a parameter scan with a hard error.
        dyn = torch._dynamo.config
        dyn.recompile_limit = max(dyn.recompile_limit, RECOMPILE_LIMIT)
        dyn.accumulated_recompile_limit = max(dyn.accumulated_recompile_limit, 64 * RECOMPILE_LIMIT)
        for name in _Stages.NAMES:
            setattr(self, name, torch.compile(getattr(stages, name), fullgraph=True, dynamic=False, **compile_kw))


def compiled_step(model: Model, dt: float, split: bool = True, **compile_kw) -> Callable[[State], State]:
    """``state -> state`` of the staged step, compiled per stage (``split``) or as one graph."""
    S = _Stages(model, dt)
    if split:
        C = _Compiled(S, **compile_kw)
        return lambda s: run_stages(C, s, S.buffers(s))
    one = torch.compile(lambda s, buf: run_stages(S, s, buf), fullgraph=True, dynamic=False, **compile_kw)
    return lambda s: one(s, S.buffers(s))


def compile_available(device: torch.device | str) -> bool:
    """Whether torch.compile can build kernels for ``device`` (a C++ compiler on CPU, Triton on CUDA)."""
    return _compile_available(torch.device(device).type)


@functools.cache
def _compile_available(kind: str) -> bool:
    dev = torch.device(kind)
    try:
        if dev.type == "cuda":
            from torch.utils._triton import has_triton

            return torch.cuda.is_available() and has_triton()
        if dev.type == "cpu":
            import shutil

            from torch._inductor import cpp_builder

            return shutil.which(cpp_builder.get_cpp_compiler()) is not None
    except Exception:  # noqa: BLE001 - any failure to probe means "not available"
        return False
    return False


CPU_GROUP_NODES = 2**20


def cpu_groups(members: int, nodes: int, max_nodes: int | None = None) -> list[slice]:
    """Consecutive member groups of at most ``max_nodes`` member-nodes (at least one member each), sizes within 1.

    On CPU a batch larger than this runs group by group (:class:`_Grouped`):
    every stage output is a fresh allocation, and above a few MB per field the
    system allocator maps and zeroes new pages for each of them every step, so
    a 16-member 512^2 batch cost 1.2-1.9x per member what one member did
    (docs/performance.md). With groups of up to 2^20 nodes (4 MB per float32
    field) it costs what one member does at 512^2, and 1.10x at 1024^2 (within
    the run-to-run spread of one member there).
    """
    max_nodes = CPU_GROUP_NODES if max_nodes is None else max_nodes
    n = max(1, -(-members * nodes // max_nodes))
    n = min(n, members)
    size, extra = divmod(members, n)
    out, i = [], 0
    for k in range(n):
        j = i + size + (1 if k < extra else 0)
        out.append(slice(i, j))
        i = j
    return out


class _Grouped:
    """The compiled CPU loop run member group by member group (:func:`cpu_groups`); same result as one batch.

    Each group has its own sub-model (its members' ``ec``, ``beta``) and
    compiled step (groups of one size share the compiled code); ``n_steps``
    steps run group after group, and the groups are joined once per call.
    """

    def __init__(self, model: Model, dt: float, groups: list[slice]):
        self.groups = groups
        self.advances = [step_loop(compiled_step(dataclasses.replace(model, ec=model.ec[g], beta=model.beta[g]), dt))
                         for g in groups]

    def __call__(self, s: State, n_steps: int) -> State:
        parts = [adv(State(**{k: getattr(s, k)[g] for k in STATE_FIELDS}), n_steps)
                 for g, adv in zip(self.groups, self.advances)]
        return State(**{k: torch.cat([getattr(x, k) for x in parts]) for k in STATE_FIELDS})


def inductor_advance(model: Model, dt: float) -> Callable[[State, int], State]:
    """``advance(state, n_steps)`` of the compiled staged step on CPU: one batch, or member groups above
    ``CPU_GROUP_NODES`` member-nodes (:func:`cpu_groups`)."""
    groups = cpu_groups(model.ec.shape[0], model.grid.ny * model.grid.nx)
    return step_loop(compiled_step(model, dt)) if len(groups) == 1 else _Grouped(model, dt, groups)
