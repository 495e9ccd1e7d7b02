"""EXPERIMENTAL until it has run on a GPU: the fused CUDA step, one Triton kernel per step running the nine stages
of :func:`torchfrac.kernels.staged.staged_step` (checked against step_fn in Triton's interpreter only;
``solver.cuda_kernel=fused`` logs a warning saying so).

The staged Triton path (``solver.cuda_kernel=staged``) writes every stage's
fields to memory: 75 words per node per step against the 18 of the State
read once and written once, which caps it near a quarter of the HBM
bandwidth floor (docs/performance.md). This kernel does on a GPU what the
fused CPU kernel (``torchfrac/kernels/csrc/fused_step.cpp``) does on a core:

- A program owns a column strip of ``BW - 8`` nodes of a band of rows of
  one member and sweeps the band upwards in chunks of ``CH`` rows. At chunk
  ``k`` stage ``s`` runs on rows ``R0 - 4 - LAG[s] + k CH + [0, CH)`` with
  ``LAG = 0,1,1,2,2,3,3,4,4`` (node stages even, cell stages odd), so every
  row a stage reads was written moments before by an earlier stage.
- Every intermediate field lives in a ring of ``RING >= CH + 3`` rows of
  ``BW`` columns in a per-program scratch area (global memory that stays in
  L1/L2), with a barrier between stages. Shifted reads (the 2x2 stencils)
  are loads from the ring; the 4 halo columns on each side of the strip and
  the 4 halo rows above and below the band are recomputed, not exchanged.
- No software pipelining (``num_stages=1``): a pipeliner that moved the
  next chunk's loads ahead of a barrier would race with the stage that
  writes them (Triton 3.9 pipelines nothing here; the setting keeps it so).
- The grid is persistent: at most ``programs`` programs loop over the
  (member, band, strip) items, so the scratch stays small enough for L2.
- Per step the kernel reads the State (and the free mask, one byte per
  component) once and writes
  the next State once; the dissipation and the void-quench energy are
  summed per item in float64 and reduced per member after the kernel (a
  deterministic sum, no atomics).

Formulas and summation order follow ``torchfrac/kernels/staged.py`` term by term, as
the C++ kernel does, so results agree with ``step_fn`` to round-off. Node
area fractions, edge weights and the constant mass come from the node
indices (they are those of :func:`torchfrac.model.make_model`, checked by
:func:`unsupported`).

Testing without a GPU: with ``TRITON_INTERPRET=1`` (set before Triton is
imported) the kernel runs on CPU tensors in Triton's interpreter
(tests/test_triton_kernel.py compares it with ``step_fn`` and checks that
no scratch address is written and read between the same two barriers), and
:func:`compile_for` builds it for a CUDA architecture ahead of time, which
checks that it lowers and reports registers and spills
(scripts/benchmarks/triton_aot.py). Its speed can only be measured on a GPU
(scripts/benchmarks/gpu_check.sh).
"""

from __future__ import annotations

import contextlib
import os

import torch
import triton
import triton.language as tl

from torchfrac.kernels.abi import KERNEL_LAWS, fused_constants, fused_unsupported, state_fields
from torchfrac.model import Model
from torchfrac.state import STATE_FIELDS, State

# 4 rows x 64 columns, 4 warps: on sm_90 116 registers in float32 (4 programs fit per SM), 236 in float64 (2),
# no spills (scripts/benchmarks/triton_aot.py)
DEFAULTS = {"CH": 4, "BW": 64, "num_warps": 4}
PROGRAMS_PER_SM = {torch.float32: 4, torch.float64: 2}

# scratch slots (each a ring of RING x BW values) of the intermediate fields
PH = tl.constexpr(0)  # phi* (node)
GWH = tl.constexpr(1)  # g(phi*) + eta (cell)
DGH = tl.constexpr(2)  # g'(phi*) (cell)
PHX = tl.constexpr(3)  # p* (node, 2)
PHY = tl.constexpr(4)
VHX = tl.constexpr(5)  # v* (node, 2)
VHY = tl.constexpr(6)
U1X = tl.constexpr(7)  # u' (node, 2)
U1Y = tl.constexpr(8)
W1 = tl.constexpr(9)  # <W(u')>_c (cell)
SIG = tl.constexpr(10)  # eight edge-stress components (cell), slots 10-17
QM = tl.constexpr(18)  # phi drive at the midpoint (cell)
PHI1 = tl.constexpr(19)  # phi' (node)
GW1 = tl.constexpr(20)  # g(phi') + eta (cell)
DG1 = tl.constexpr(21)  # g'(phi') (cell)
V1X = tl.constexpr(22)  # v' (node, 2)
V1Y = tl.constexpr(23)
Q1 = tl.constexpr(24)  # phi drive at the new state (cell)
NSLOT_C = tl.constexpr(25)
NSLOT = NSLOT_C.value

# scalar constants (in the model's dtype), in this order
CONSTANTS = ("dt", "inv_dx", "eta", "keep", "keep_h", "half_dt", "dx2", "lap_s", "void_c", "neg_dx",
             "jmin", "jg", "slope0", "c_j2", "c_j3", "inv_jmin", "inv_2jmin")


def interpreting() -> bool:
    """Whether Triton runs in its CPU interpreter (``TRITON_INTERPRET=1``)."""
    return os.environ.get("TRITON_INTERPRET", "0") not in ("", "0")


@triton.jit
def _g(p):
    p2 = p * p
    return (p2 * p) * (4.0 - 3.0 * p)


@triton.jit
def _dg(p):
    return ((12.0 * p) * p) * (1.0 - p)


@triton.jit
def _min0(x):  # torch.clamp(x, max=0)
    return tl.where(x > 0.0, 0.0, x)


@triton.jit
def _maxi(a, b):  # torch.maximum(a, b)
    return tl.where(a < b, b, a)


@triton.jit
def _put(sp, slot: tl.constexpr, j, cc, x, RING: tl.constexpr, BW: tl.constexpr):
    """Store the chunk ``x`` [CH, BW] of rows ``j`` [CH, 1] into the ring ``slot``."""
    tl.store(sp + slot * (RING * BW) + ((j + 4 * RING) % RING) * BW + cc, x)


@triton.jit
def _get(sp, slot: tl.constexpr, j, cc, dr: tl.constexpr, dc: tl.constexpr, RING: tl.constexpr,
         BW: tl.constexpr):
    """Ring ``slot`` at rows ``j + dr``, columns ``cc + dc`` (0 outside the strip's columns)."""
    ptr = sp + slot * (RING * BW) + ((j + (dr + 4 * RING)) % RING) * BW + (cc + dc)
    if dc == 0:
        x = tl.load(ptr)
    else:
        # the row term is always true: it gives the column mask the chunk's [CH, BW] shape
        x = tl.load(ptr, mask=(cc + dc >= 0) & (cc + dc < BW) & (j >= -4 * RING), other=0.0)
    return x


@triton.jit
def _law(F11, F12, F21, F22, jmin, jg, slope0, c_j2, c_j3, inv_jmin, inv_2jmin, NEO: tl.constexpr):
    """W and P = dW/dF of one triangle (mu units): torchfrac.materials, as in fused_step.cpp."""
    if NEO:
        d = F11 * F22 - F12 * F21
        hi = d >= jmin
        dl = tl.where(d < jg, jg, d)
        e = tl.where(hi, d, dl + jmin)
        ie = 1.0 / e
        inv1 = tl.where(hi, ie, inv_jmin)
        inv2 = tl.where(hi, inv_2jmin, ie)
        dm = d - jg
        h = ((inv1 * inv1 + (8.0 * inv2) * inv2) - c_j2) + slope0 * tl.where(dm > 0.0, 0.0, dm)
        dh = ((((-2.0 * inv1) * inv1) * inv1) - (((16.0 * inv2) * inv2) * inv2)) + c_j3
        W = 0.5 * (((((F11 * F11 + F12 * F12) + F21 * F21) + F22 * F22) + h) - 3.0)
        c = 0.5 * dh
        return W, F11 + c * F22, F12 - c * F21, F21 - c * F12, F22 + c * F11
    else:
        e11 = F11 - 1.0
        e22 = F22 - 1.0
        e12 = 0.5 * (F12 + F21)
        tr = e11 + e22
        W = ((e11 * e11 + e22 * e22) + (2.0 * e12) * e12) + tr * tr
        s = 2.0 * e12
        return W, 2.0 * e11 + 2.0 * tr, s, s, 2.0 * e22 + 2.0 * tr


@triton.jit
def _corners(sp, S: tl.constexpr, j, cc, RING: tl.constexpr, BW: tl.constexpr):
    """A node field at the four corners (SW, SE, NW, NE) of the cells with lower-left nodes (j, cc)."""
    return (_get(sp, S, j, cc, 0, 0, RING, BW), _get(sp, S, j, cc, 0, 1, RING, BW),
            _get(sp, S, j, cc, 1, 0, RING, BW), _get(sp, S, j, cc, 1, 1, RING, BW))


@triton.jit
def _v2_mean(sp, SX: tl.constexpr, SY: tl.constexpr, j, cc, RING: tl.constexpr, BW: tl.constexpr):
    """Cell mean of |v|^2 over the four corners (the kinetic term of the phi drive, f = g)."""
    ax, bx, cx, dx = _corners(sp, SX, j, cc, RING, BW)
    ay, by, cy, dy = _corners(sp, SY, j, cc, RING, BW)
    return 0.25 * ((((ax * ax + ay * ay) + (bx * bx + by * by)) + (cx * cx + cy * cy)) + (dx * dx + dy * dy))


@triton.jit
def _avg_T(sp, S: tl.constexpr, j, cc, RING: tl.constexpr, BW: tl.constexpr):
    """Mean over the four cells around a node (zero outside the grid): cell_avg_T."""
    return 0.25 * ((_get(sp, S, j, cc, 0, 0, RING, BW) + _get(sp, S, j, cc, 0, -1, RING, BW))
                   + (_get(sp, S, j, cc, -1, 0, RING, BW) + _get(sp, S, j, cc, -1, -1, RING, BW)))


@triton.jit
def _cell_mean(sp, S: tl.constexpr, j, cc, RING: tl.constexpr, BW: tl.constexpr):
    """Mean of a node field over the four corners of each cell."""
    a, b, c, d = _corners(sp, S, j, cc, RING, BW)
    return 0.25 * (((a + b) + c) + d)


@triton.jit
def _member(u, p, phi, f, r, w, bb, nn, nc):
    """Pointers to member ``bb`` (int64) of the six State fields (u, p, force: 2 channels; strain: cells)."""
    return u + bb * (2 * nn), p + bb * (2 * nn), phi + bb * nn, f + bb * (2 * nn), r + bb * nn, w + bb * nc


@triton.jit
def _node_rows(j, i, ny, nx, col_in, own_c, r0, r1, ax_, hx_):
    """Of a chunk of node rows ``j``: in-grid mask, owned mask, offsets, area V and 1/(2 V)."""
    edge = (j == 0) | (j == ny - 1)
    return ((j >= 0) & (j < ny) & col_in, (j >= r0) & (j < r1) & own_c, j * nx + i,
            tl.where(edge, 0.5, 1.0) * ax_, tl.where(edge, 1.0, 0.5) * hx_)


@triton.jit
def _phase_cells(sp, SRC: tl.constexpr, GW: tl.constexpr, DG: tl.constexpr, j, cc, cell_c, ny, eta,
                 RING: tl.constexpr, BW: tl.constexpr):
    """Cell stage of a phase field: g + eta (zero outside the grid) and g' of its cell mean."""
    cv = (j >= 0) & (j < ny - 1) & cell_c
    pc = _cell_mean(sp, SRC, j, cc, RING, BW)
    _put(sp, GW, j, cc, tl.where(cv, _g(pc) + eta, 0.0), RING, BW)
    _put(sp, DG, j, cc, _dg(pc), RING, BW)


@triton.jit
def _lap(sp, S: tl.constexpr, j, cc, i, ny, nx, wx, lap_s, RING: tl.constexpr, BW: tl.constexpr):
    """``-edge_div(edge_diff(phi))`` at nodes: weighted edge differences, no edge outside the grid."""
    c = _get(sp, S, j, cc, 0, 0, RING, BW)
    wy = tl.where((j == 0) | (j == ny - 1), 1.0, 2.0)
    eh1 = tl.where(i < nx - 1, wy * (_get(sp, S, j, cc, 0, 1, RING, BW) - c), 0.0)
    eh0 = tl.where(i >= 1, wy * (c - _get(sp, S, j, cc, 0, -1, RING, BW)), 0.0)
    ev1 = tl.where(j < ny - 1, wx * (_get(sp, S, j, cc, 1, 0, RING, BW) - c), 0.0)
    ev0 = tl.where(j >= 1, wx * (c - _get(sp, S, j, cc, -1, 0, RING, BW)), 0.0)
    return ((eh1 - eh0) + (ev1 - ev0)) * lap_s


# one build per (dtype, flags, CH, BW, RING, warps), not one per grid size / divisibility of the integers
@triton.jit(do_not_specialize=["n_members", "ny", "nx", "n_items", "n_bands", "n_strips", "band_rows"])
def fused_step_kernel(u_ptr, p_ptr, phi_ptr, f_ptr, r_ptr, w_ptr,
                      uo_ptr, po_ptr, phio_ptr, fo_ptr, ro_ptr, wo_ptr,
                      free_ptr, cst_ptr, mem_ptr, scratch_ptr, part_ptr,
                      n_members, ny, nx, n_items, n_bands, n_strips, band_rows,
                      DEG: tl.constexpr, QUENCH: tl.constexpr, NEO: tl.constexpr,
                      CH: tl.constexpr, BW: tl.constexpr, RING: tl.constexpr):
    """One step of every member: State (u, p, phi, force, rate, strain) in, the next one out.

    ``part_ptr`` [2, n_items] (float64) receives each item's dissipation sum
    (sum of V dphi^2) and void-quench kinetic energy.
    """
    pid = tl.program_id(0)
    nprog = tl.num_programs(0)
    dt = tl.load(cst_ptr + 0)
    inv = tl.load(cst_ptr + 1)
    eta = tl.load(cst_ptr + 2)
    keep = tl.load(cst_ptr + 3)
    keep_h = tl.load(cst_ptr + 4)
    half_dt = tl.load(cst_ptr + 5)
    dx2 = tl.load(cst_ptr + 6)
    lap_s = tl.load(cst_ptr + 7)
    void_c = tl.load(cst_ptr + 8)
    neg_dx = tl.load(cst_ptr + 9)
    jmin = tl.load(cst_ptr + 10)
    jg = tl.load(cst_ptr + 11)
    slope0 = tl.load(cst_ptr + 12)
    c_j2 = tl.load(cst_ptr + 13)
    c_j3 = tl.load(cst_ptr + 14)
    inv_jmin = tl.load(cst_ptr + 15)
    inv_2jmin = tl.load(cst_ptr + 16)
    rows = tl.arange(0, CH)[:, None]
    cc = tl.arange(0, BW)[None, :]
    sp = scratch_ptr + pid.to(tl.int64) * (NSLOT_C * RING * BW)
    nn = ny * nx
    ncx = nx - 1
    for item in range(pid, n_items, nprog):
        strip = item % n_strips
        band = (item // n_strips) % n_bands
        b = item // (n_strips * n_bands)
        r0 = band * band_rows
        r1 = tl.minimum(r0 + band_rows, ny)
        i = strip * (BW - 8) - 4 + cc
        col_in = (i >= 0) & (i < nx)
        cell_c = (i >= 0) & (i < nx - 1)
        own_c = (cc >= 4) & (cc < BW - 4) & (i < nx)
        wx = tl.where((i == 0) | (i == nx - 1), 1.0, 2.0)
        ax_ = tl.where((i == 0) | (i == nx - 1), 0.5, 1.0)
        hx_ = tl.where((i == 0) | (i == nx - 1), 2.0, 1.0)  # 0.5 / area = hy_ hx_, exact, without a division
        bb = b.to(tl.int64)
        u_b, p_b, phi_b, f_b, r_b, w_b = _member(u_ptr, p_ptr, phi_ptr, f_ptr, r_ptr, w_ptr, bb, nn, (ny - 1) * ncx)
        uo_b, po_b, phio_b, fo_b, ro_b, wo_b = _member(uo_ptr, po_ptr, phio_ptr, fo_ptr, ro_ptr, wo_ptr, bb, nn,
                                                       (ny - 1) * ncx)
        b2dt = tl.load(mem_ptr + b)
        kin = tl.load(mem_ptr + n_members + b)
        inv_ec = tl.load(mem_ptr + 2 * n_members + b)
        acc_d = tl.full([CH, BW], 0.0, tl.float64)
        acc_r = tl.full([CH, BW], 0.0, tl.float64)
        n_iter = tl.cdiv(r1 - r0 + 8, CH)
        for k in range(n_iter):
            base = r0 - 4 + k * CH + rows
            # S0 n_half (lag 0): phi* = max(phi + dt/2 min(rate, 0), sqrt(theta) phi)
            j = base
            m = (j >= 0) & (j < ny) & col_in
            off = j * nx + i
            phi0 = tl.load(phi_b + off, mask=m, other=0.0)
            rt = tl.load(r_b + off, mask=m, other=0.0)
            _put(sp, PH, j, cc, _maxi(phi0 + half_dt * _min0(rt), keep_h * phi0), RING, BW)
            tl.debug_barrier()
            # S1 c_phi_half (lag 1): g + eta and g' of the cell mean of phi* (g + eta zero outside the grid)
            _phase_cells(sp, PH, GWH, DGH, base - 1, cc, cell_c, ny, eta, RING, BW)
            tl.debug_barrier()
            # S2 n_drift (lag 1): p* = p + dt/2 beta^2 F, v* = p*/M(phi*), u' = u + dt v*
            j = base - 1
            m, own, off, area, hia = _node_rows(j, i, ny, nx, col_in, own_c, r0, r1, ax_, hx_)
            if DEG:
                M = dx2 * _avg_T(sp, GWH, j, cc, RING, BW)
            else:
                M = dx2 * area
            hx = tl.load(p_b + off, mask=m, other=0.0) + b2dt * tl.load(f_b + off, mask=m, other=0.0)
            hy = tl.load(p_b + nn + off, mask=m, other=0.0) + b2dt * tl.load(f_b + nn + off, mask=m, other=0.0)
            vx = hx / M
            vy = hy / M
            ux = tl.load(u_b + off, mask=m, other=0.0) + dt * vx
            uy = tl.load(u_b + nn + off, mask=m, other=0.0) + dt * vy
            _put(sp, PHX, j, cc, hx, RING, BW)
            _put(sp, PHY, j, cc, hy, RING, BW)
            _put(sp, VHX, j, cc, vx, RING, BW)
            _put(sp, VHY, j, cc, vy, RING, BW)
            _put(sp, U1X, j, cc, ux, RING, BW)
            _put(sp, U1Y, j, cc, uy, RING, BW)
            tl.store(uo_b + off, ux, mask=own)
            tl.store(uo_b + nn + off, uy, mask=own)
            tl.debug_barrier()
            # S3 c_strain (lag 2): W(u') and the eight edge stresses of the four triangles, drive at the midpoint
            j = base - 2
            cv = (j >= 0) & (j < ny - 1) & cell_c
            x0, x0p, x1, x1p = _corners(sp, U1X, j, cc, RING, BW)
            y0, y0p, y1, y1p = _corners(sp, U1Y, j, cc, RING, BW)
            xb = (x0p - x0) * inv
            xt = (x1p - x1) * inv
            xl = (x1 - x0) * inv
            xr = (x1p - x0p) * inv
            yb = (y0p - y0) * inv
            yt = (y1p - y1) * inv
            yl = (y1 - y0) * inv
            yr = (y1p - y0p) * inv
            Wa, a11, a12, a21, a22 = _law(1.0 + xb, xl, yb, 1.0 + yl, jmin, jg, slope0, c_j2, c_j3, inv_jmin,
                                          inv_2jmin, NEO)
            Wb, b11, b12, b21, b22 = _law(1.0 + xb, xr, yb, 1.0 + yr, jmin, jg, slope0, c_j2, c_j3, inv_jmin,
                                          inv_2jmin, NEO)
            Wc, c11, c12, c21, c22 = _law(1.0 + xt, xl, yt, 1.0 + yl, jmin, jg, slope0, c_j2, c_j3, inv_jmin,
                                          inv_2jmin, NEO)
            Wd, d11, d12, d21, d22 = _law(1.0 + xt, xr, yt, 1.0 + yr, jmin, jg, slope0, c_j2, c_j3, inv_jmin,
                                          inv_2jmin, NEO)
            W = 0.25 * (((Wa + Wb) + Wc) + Wd)
            _put(sp, W1, j, cc, W, RING, BW)
            _put(sp, SIG + 0, j, cc, tl.where(cv, 0.25 * (a11 + b11), 0.0), RING, BW)
            _put(sp, SIG + 1, j, cc, tl.where(cv, 0.25 * (c11 + d11), 0.0), RING, BW)
            _put(sp, SIG + 2, j, cc, tl.where(cv, 0.25 * (a12 + c12), 0.0), RING, BW)
            _put(sp, SIG + 3, j, cc, tl.where(cv, 0.25 * (b12 + d12), 0.0), RING, BW)
            _put(sp, SIG + 4, j, cc, tl.where(cv, 0.25 * (a21 + b21), 0.0), RING, BW)
            _put(sp, SIG + 5, j, cc, tl.where(cv, 0.25 * (c21 + d21), 0.0), RING, BW)
            _put(sp, SIG + 6, j, cc, tl.where(cv, 0.25 * (a22 + c22), 0.0), RING, BW)
            _put(sp, SIG + 7, j, cc, tl.where(cv, 0.25 * (b22 + d22), 0.0), RING, BW)
            coff = j * ncx + i
            st = tl.load(w_b + coff, mask=cv, other=0.0)
            qq = (0.5 * (st + W)) * inv_ec - 1.0
            if DEG:
                qq = qq - kin * _v2_mean(sp, VHX, VHY, j, cc, RING, BW)
            _put(sp, QM, j, cc, tl.where(cv, _get(sp, DGH, j, cc, 0, 0, RING, BW) * qq, 0.0), RING, BW)
            tl.store(wo_b + coff, W, mask=cv & (j >= r0) & (j < r1) & own_c)
            tl.debug_barrier()
            # S4 n_phi (lag 2): phi' = max(phi + dt min(R*, 0), theta phi)
            j = base - 2
            m, own, off, area, hia = _node_rows(j, i, ny, nx, col_in, own_c, r0, r1, ax_, hx_)
            rr = (_lap(sp, PH, j, cc, i, ny, nx, wx, lap_s, RING, BW) - _avg_T(sp, QM, j, cc, RING, BW)) * hia
            phi0 = tl.load(phi_b + off, mask=m, other=0.0)
            phi1 = _maxi(phi0 + dt * _min0(rr), keep * phi0)
            _put(sp, PHI1, j, cc, phi1, RING, BW)
            tl.store(phio_b + off, phi1, mask=own)
            tl.debug_barrier()
            # S5 c_phi (lag 3): g + eta and g' of the cell mean of phi'
            _phase_cells(sp, PHI1, GW1, DG1, base - 3, cc, cell_c, ny, eta, RING, BW)
            tl.debug_barrier()
            # S6 n_kick (lag 3): F' of (g + eta) sigma, p' = p* + dt/2 beta^2 F', void quench, v' = p'/M(phi')
            j = base - 3
            m, own, off, area, hia = _node_rows(j, i, ny, nx, col_in, own_c, r0, r1, ax_, hx_)
            g00 = _get(sp, GW1, j, cc, 0, 0, RING, BW)
            g01 = _get(sp, GW1, j, cc, 0, -1, RING, BW)
            g10 = _get(sp, GW1, j, cc, -1, 0, RING, BW)
            g11 = _get(sp, GW1, j, cc, -1, -1, RING, BW)
            cx = (((-(g00 * _get(sp, SIG + 0, j, cc, 0, 0, RING, BW)) - g00 * _get(sp, SIG + 2, j, cc, 0, 0, RING, BW))
                   + (g01 * _get(sp, SIG + 0, j, cc, 0, -1, RING, BW) - g01 * _get(sp, SIG + 3, j, cc, 0, -1, RING, BW)))
                  + ((g10 * _get(sp, SIG + 2, j, cc, -1, 0, RING, BW) - g10 * _get(sp, SIG + 1, j, cc, -1, 0, RING, BW))
                     + (g11 * _get(sp, SIG + 1, j, cc, -1, -1, RING, BW)
                        + g11 * _get(sp, SIG + 3, j, cc, -1, -1, RING, BW))))
            cy = (((-(g00 * _get(sp, SIG + 4, j, cc, 0, 0, RING, BW)) - g00 * _get(sp, SIG + 6, j, cc, 0, 0, RING, BW))
                   + (g01 * _get(sp, SIG + 4, j, cc, 0, -1, RING, BW) - g01 * _get(sp, SIG + 7, j, cc, 0, -1, RING, BW)))
                  + ((g10 * _get(sp, SIG + 6, j, cc, -1, 0, RING, BW) - g10 * _get(sp, SIG + 5, j, cc, -1, 0, RING, BW))
                     + (g11 * _get(sp, SIG + 5, j, cc, -1, -1, RING, BW)
                        + g11 * _get(sp, SIG + 7, j, cc, -1, -1, RING, BW))))
            f1x = tl.where(tl.load(free_ptr + off, mask=m, other=0) != 0, neg_dx * cx, 0.0)
            f1y = tl.where(tl.load(free_ptr + nn + off, mask=m, other=0) != 0, neg_dx * cy, 0.0)
            p1x = _get(sp, PHX, j, cc, 0, 0, RING, BW) + b2dt * f1x
            p1y = _get(sp, PHY, j, cc, 0, 0, RING, BW) + b2dt * f1y
            if DEG:
                M = dx2 * (0.25 * ((g00 + g01) + (g10 + g11)))
            else:
                M = dx2 * area
            if QUENCH:
                kp = tl.where(M < void_c * area, 0.0, 1.0)
                ke = (p1x * p1x + p1y * p1y) / M
                acc_r += tl.where(own, ((1.0 - kp) * ke).to(tl.float64), 0.0)
                p1x = p1x * kp
                p1y = p1y * kp
            _put(sp, V1X, j, cc, p1x / M, RING, BW)
            _put(sp, V1Y, j, cc, p1y / M, RING, BW)
            tl.store(fo_b + off, f1x, mask=own)
            tl.store(fo_b + nn + off, f1y, mask=own)
            tl.store(po_b + off, p1x, mask=own)
            tl.store(po_b + nn + off, p1y, mask=own)
            tl.debug_barrier()
            # S7 c_drive (lag 4): phi drive g' (W'/(e_c/mu) - 1 - |v'|^2 / (2 (e_c/mu) beta^2)) at the new state
            j = base - 4
            cv = (j >= 0) & (j < ny - 1) & cell_c
            qq = _get(sp, W1, j, cc, 0, 0, RING, BW) * inv_ec - 1.0
            if DEG:
                qq = qq - kin * _v2_mean(sp, V1X, V1Y, j, cc, RING, BW)
            _put(sp, Q1, j, cc, tl.where(cv, _get(sp, DG1, j, cc, 0, 0, RING, BW) * qq, 0.0), RING, BW)
            tl.debug_barrier()
            # S8 n_rate (lag 4): phi-rate at the new state; dissipation sum_V dphi^2 of the step
            j = base - 4
            m, own, off, area, hia = _node_rows(j, i, ny, nx, col_in, own_c, r0, r1, ax_, hx_)
            rate = (_lap(sp, PHI1, j, cc, i, ny, nx, wx, lap_s, RING, BW) - _avg_T(sp, Q1, j, cc, RING, BW)) * hia
            tl.store(ro_b + off, rate, mask=own)
            dp = _get(sp, PHI1, j, cc, 0, 0, RING, BW) - tl.load(phi_b + off, mask=m, other=0.0)
            acc_d += tl.where(own, ((area * dp) * dp).to(tl.float64), 0.0)
        tl.store(part_ptr + item, tl.sum(acc_d))
        tl.store(part_ptr + n_items + item, tl.sum(acc_r))


def unsupported(model: Model) -> str | None:
    """Why ``model`` cannot run on the fused Triton step (None if it can)."""
    why = fused_unsupported(model)
    if why is not None:
        return why
    g = model.grid
    if not bool(((model.free == 0) | (model.free == 1)).all()):
        return "a free mask with values other than 0 and 1"
    ay = torch.ones(g.ny, dtype=model.dtype)
    ay[0] = ay[-1] = 0.5
    ax = torch.ones(g.nx, dtype=model.dtype)
    ax[0] = ax[-1] = 0.5
    if not torch.equal(model.area.detach().cpu().view(g.ny, g.nx), ay[:, None] * ax[None, :]):
        return "node areas other than those of a rectangular grid (1 inside, 1/2 on edges, 1/4 at corners)"
    if model.device.type != "cuda" and not (model.device.type == "cpu" and interpreting()):
        return f"device {model.device.type} (the fused Triton step needs CUDA, or TRITON_INTERPRET=1 on CPU)"
    return None


def choose_band_rows(ny: int, columns: int, programs: int) -> int:
    """Rows per band that minimise the modelled time of a step: waves x (band rows + 8 halo rows).

    ``columns`` = members x strips; a band splits each into ``ceil(ny / rows)``
    items, which ``programs`` resident programs run in
    ``ceil(items / programs)`` waves of equal time, each item costing its
    rows plus the 8 recomputed halo rows. Few tall bands waste the last,
    partly empty wave; many short ones waste halo rows. At least 8 rows per
    band; ties go to taller bands.
    """
    best = None
    for n_bands in range(1, max(1, ny // 8) + 1):
        rows = -(-ny // n_bands)
        waves = -(-(columns * -(-ny // rows)) // programs)
        cost = waves * (rows + 8)
        if best is None or cost < best[0]:
            best = (cost, rows)
    return best[1]


def _programs(device: torch.device, per_sm: int) -> int:
    if device.type == "cuda":
        return torch.cuda.get_device_properties(device).multi_processor_count * per_sm
    return 3  # the interpreter: a few programs, so the persistent loop runs several items each


class FusedTritonStep:
    """``state -> state``: one step of the fused Triton kernel for one model and dt.

    ``CH`` rows per chunk, ``BW`` columns per strip (``BW - 8`` owned),
    ``RING`` rows per ring (default ``CH + 3``), ``band_rows`` rows per band
    (default: :func:`choose_band_rows`), ``programs``
    persistent programs (default ``programs_per_sm`` per SM: as many as the
    registers let be resident, :data:`PROGRAMS_PER_SM`), ``fp_fusion``
    (contract ``a*b + c`` into FMA; off to tell round-off of contraction
    apart from a defect). The scratch and
    partial-sum buffers are kept between calls (one object must not run two
    steps at once). Pure otherwise: the input State is not changed.
    """

    def __init__(self, model: Model, dt: float, CH: int = DEFAULTS["CH"], BW: int = DEFAULTS["BW"],
                 RING: int | None = None, band_rows: int | None = None, programs: int | None = None,
                 num_warps: int = DEFAULTS["num_warps"], programs_per_sm: int | None = None,
                 fp_fusion: bool = True):
        if BW < 16 or BW & (BW - 1) or CH < 1 or CH & (CH - 1):
            raise ValueError(f"BW={BW} must be a power of 2 >= 16 and CH={CH} a power of 2")
        self.RING = CH + 3 if RING is None else int(RING)
        if self.RING < CH + 3:
            raise ValueError(f"RING={self.RING} < CH + 3 = {CH + 3}: the ring would overwrite rows still to be read")
        why = unsupported(model)
        if why is not None:
            raise ValueError(f"the fused Triton step does not support {why}")
        self.model, self.dt, self.CH, self.BW, self.num_warps = model, float(dt), int(CH), int(BW), int(num_warps)
        g, T, dev = model.grid, model.dtype, model.device
        B = model.ec.shape[0]
        self.n_strips = -(-g.nx // (BW - 8))
        if programs_per_sm is None:
            programs_per_sm = PROGRAMS_PER_SM[T]
        programs = _programs(dev, programs_per_sm) if programs is None else int(programs)
        self.fp_fusion = bool(fp_fusion)
        if band_rows is None:
            band_rows = choose_band_rows(g.ny, B * self.n_strips, programs)
        self.band_rows = max(1, int(band_rows))
        self.n_bands = -(-g.ny // self.band_rows)
        self.n_items = B * self.n_bands * self.n_strips
        self.programs = max(1, min(programs, self.n_items))
        sc, mem = fused_constants(model, self.dt)
        cst = torch.tensor([sc.get(k, 0.0) for k in CONSTANTS], dtype=T)
        jmin = cst[CONSTANTS.index("jmin")]
        cst[CONSTANTS.index("inv_jmin")] = 1.0 / jmin  # in the kernel's dtype, as fused_step.cpp computes them
        cst[CONSTANTS.index("inv_2jmin")] = 1.0 / (jmin + jmin)
        self.cst = cst.to(dev)
        self.mem = torch.stack([mem["b2dt"], mem["kin"], mem["inv_ec"]]).to(T).contiguous()
        self.rem_c = mem["rem_c"].to(T)
        self.diss_c = sc["diss_c"]
        self.free = (model.free.detach() != 0).to(torch.uint8).contiguous()  # 2 bytes per node instead of 2 words
        self.flags = {"DEG": model.mass == "degraded", "QUENCH": bool(model.quenches),
                      "NEO": KERNEL_LAWS[model.elasticity] != 0}
        self.scratch = torch.empty(self.programs * NSLOT * self.RING * BW, dtype=T, device=dev)
        self.part = torch.empty(2 * self.n_items, dtype=torch.float64, device=dev)

    def launch(self, s: State) -> State:
        """Run the kernel on ``s`` (checked) and return the next State."""
        m, g = self.model, self.model.grid
        B = m.ec.shape[0]
        src = state_fields(m, s)
        out = [torch.empty_like(x) for x in src[:6]]
        with torch.cuda.device(m.device) if m.device.type == "cuda" else contextlib.nullcontext():
            fused_step_kernel[(self.programs,)](
                *src[:6], *out, self.free, self.cst, self.mem, self.scratch, self.part,
                B, g.ny, g.nx, self.n_items, self.n_bands, self.n_strips, self.band_rows,
                CH=self.CH, BW=self.BW, RING=self.RING, num_warps=self.num_warps, num_stages=1,
                enable_fp_fusion=self.fp_fusion, **self.flags)
        part = self.part.view(2, B, -1).sum(-1)
        diss = src[6] + self.diss_c * part[0].to(m.dtype)
        if self.flags["QUENCH"]:
            diss = diss + part[1].to(m.dtype) / self.rem_c
        return State(**dict(zip(STATE_FIELDS, [*out, diss])))

    __call__ = launch


def compile_for(arch: int = 90, dtype: torch.dtype = torch.float32, deg: bool = True, quench: bool = True,
                neo: bool = True, CH: int = DEFAULTS["CH"], BW: int = DEFAULTS["BW"], RING: int | None = None,
                num_warps: int = DEFAULTS["num_warps"]):
    """Build the kernel ahead of time for CUDA compute capability ``arch`` (no GPU needed): the CompiledKernel."""
    from triton.backends.compiler import GPUTarget
    from triton.compiler import ASTSource

    t = {torch.float32: "*fp32", torch.float64: "*fp64"}[dtype]
    const = {"DEG": deg, "QUENCH": quench, "NEO": neo, "CH": CH, "BW": BW, "RING": CH + 3 if RING is None else RING}
    special = {"free_ptr": "*u8", "part_ptr": "*fp64"}
    sig = {}
    for k in fused_step_kernel.arg_names:  # in the kernel's argument order
        sig[k] = "constexpr" if k in const else special.get(k, t if k.endswith("_ptr") else "i32")
    src = ASTSource(fn=fused_step_kernel, signature=sig, constexprs=const)
    opts = {"num_warps": num_warps, "num_stages": 1, "enable_fp_fusion": True}
    return triton.compile(src, target=GPUTarget("cuda", arch, 32), options=opts)
