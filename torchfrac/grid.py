"""Uniform square grid of a strip and its stencils.

Nodes carry the fields (phi, u); cells are the squares between four nodes.
Array layout is ``[batch, channel, ny, nx]``: rows are y (increasing with the
row index), columns are x. Lengths are in units of the dissipation-zone size
xi.

Every spatial derivative is a 2x2 convolution from nodes to cells, and every
divergence is its exact transpose with the same kernel, so forces computed
with them are exact gradients of the discrete energy. Two interchangeable
evaluations of the same kernels (``grid.stencil``): ``shift`` (the default:
the kernel's non-zero taps applied as shifted slices, which torch.compile can
also fuse with the pointwise work around them) and ``conv`` (``conv2d`` /
``conv_transpose2d``, whose transposed convolution is 5-50 times slower on
CPU with torch 2.13, docs/notes/stencils-and-sponge-slices.md). Tests check both agree and are
exact transposes.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F

from torchfrac.errors import ConfigError

# Edge differences of a node field inside one cell, in this channel order:
# 0 Dx on the bottom edge, 1 Dx on the top edge, 2 Dy on the left edge,
# 3 Dy on the right edge. Kernel rows are y (row 0 = lower y), columns x.
_EDGE_KERNELS = (
    ((-1.0, 1.0), (0.0, 0.0)),
    ((0.0, 0.0), (-1.0, 1.0)),
    ((-1.0, 0.0), (1.0, 0.0)),
    ((0.0, -1.0), (0.0, 1.0)),
)


@dataclass(frozen=True)
class Grid:
    """Node grid of a strip ``[0, W] x [-H/2, H/2]`` with spacing ``dx`` (xi).

    Node ``(j, i)`` sits at ``x = i dx``, ``y = -H/2 + j dx``.
    """

    nx: int
    ny: int
    dx: float

    @property
    def W(self) -> float:
        """Strip length in xi."""
        return (self.nx - 1) * self.dx

    @property
    def H(self) -> float:
        """Strip height in xi."""
        return (self.ny - 1) * self.dx

    @property
    def n_cells(self) -> int:
        """Number of nodes (the grid points that carry the fields)."""
        return self.nx * self.ny

    def coords(self, dtype: torch.dtype = torch.float64, device: str | torch.device = "cpu"):
        """Node coordinates ``(x [nx], y [ny])`` in xi; y is symmetric about 0."""
        x = torch.arange(self.nx, dtype=torch.float64) * self.dx
        j = torch.arange(self.ny, dtype=torch.float64)
        y = (j - (self.ny - 1) / 2) * self.dx
        return x.to(dtype=dtype, device=device), y.to(dtype=dtype, device=device)


@dataclass(frozen=True)
class Stencils:
    """Convolution kernels of one grid, on one device and dtype.

    ``edge1``: ``[4, 1, 2, 2]`` edge differences (1/xi) of a scalar field;
    ``edge2``: ``[8, 1, 2, 2]`` the same for both components of u (groups=2);
    ``avg``: ``[1, 1, 2, 2]`` cell average of a node field.
    """

    edge1: torch.Tensor
    edge2: torch.Tensor
    avg: torch.Tensor
    dx: float = 1.0
    backend: str = "shift"

    @staticmethod
    def build(dx: float, dtype: torch.dtype, device: str | torch.device, backend: str = "shift") -> Stencils:
        if backend not in STENCIL_BACKENDS:
            raise ConfigError(f"grid.stencil={backend!r} is unknown; allowed: {list(STENCIL_BACKENDS)}")
        k = torch.tensor(_EDGE_KERNELS, dtype=torch.float64).unsqueeze(1) / dx
        avg = torch.full((1, 1, 2, 2), 0.25, dtype=torch.float64)
        return Stencils(
            edge1=k.to(dtype=dtype, device=device),
            edge2=torch.cat([k, k]).to(dtype=dtype, device=device),
            avg=avg.to(dtype=dtype, device=device),
            dx=float(dx),
            backend=backend,
        )


STENCIL_BACKENDS = ("conv", "shift")
_AVG_KERNELS = (((0.25, 0.25), (0.25, 0.25)),)


def _shift_conv(field: torch.Tensor, kernels, scale: float) -> torch.Tensor:
    """``conv2d`` of each channel with each 2x2 kernel, as sums of shifted slices."""
    h, w = field.shape[-2] - 1, field.shape[-1] - 1
    out = []
    for c in range(field.shape[1]):
        f = field[:, c : c + 1]
        for k in kernels:
            acc = None
            for a in (0, 1):
                for b in (0, 1):
                    if k[a][b] != 0.0:
                        term = f[:, :, a : a + h, b : b + w] * (k[a][b] * scale)
                        acc = term if acc is None else acc + term
            out.append(acc)
    return torch.cat(out, dim=1) if len(out) > 1 else out[0]


def _shift_conv_T(cell: torch.Tensor, kernels, scale: float) -> torch.Tensor:
    """Exact transpose of :func:`_shift_conv` (``conv_transpose2d`` with the same kernels)."""
    nk = len(kernels)
    nc = cell.shape[1] // nk
    b_, h, w = cell.shape[0], cell.shape[-2], cell.shape[-1]
    outs = []
    for c in range(nc):
        out = cell.new_zeros(b_, 1, h + 1, w + 1)
        for a in (0, 1):
            for b in (0, 1):
                acc = None
                for j, k in enumerate(kernels):
                    if k[a][b] != 0.0:
                        term = cell[:, c * nk + j : c * nk + j + 1] * (k[a][b] * scale)
                        acc = term if acc is None else acc + term
                if acc is not None:
                    out[:, :, a : a + h, b : b + w] += acc
        outs.append(out)
    return torch.cat(outs, dim=1) if nc > 1 else outs[0]


def edge_diff(field: torch.Tensor, st: Stencils) -> torch.Tensor:
    """Edge differences ``[B, 4C, ny-1, nx-1]`` of a node field ``[B, C, ny, nx]`` (C = 1 or 2)."""
    c = field.shape[1]
    if st.backend == "shift":
        return _shift_conv(field, _EDGE_KERNELS, 1.0 / st.dx)
    return F.conv2d(field, st.edge1 if c == 1 else st.edge2, groups=c)


def edge_div(edge: torch.Tensor, st: Stencils) -> torch.Tensor:
    """Exact transpose of :func:`edge_diff`: cell edge values -> node field."""
    c = edge.shape[1] // 4
    if st.backend == "shift":
        return _shift_conv_T(edge, _EDGE_KERNELS, 1.0 / st.dx)
    return F.conv_transpose2d(edge, st.edge1 if c == 1 else st.edge2, groups=c)


def cell_avg(field: torch.Tensor, st: Stencils) -> torch.Tensor:
    """Average of the four corner nodes of each cell, ``[B, 1, ny-1, nx-1]``."""
    if st.backend == "shift":
        return _shift_conv(field, _AVG_KERNELS, 1.0)
    return F.conv2d(field, st.avg)


def cell_avg_T(cell: torch.Tensor, st: Stencils) -> torch.Tensor:
    """Exact transpose of :func:`cell_avg`: each cell gives 1/4 of its value to its corners."""
    if st.backend == "shift":
        return _shift_conv_T(cell, _AVG_KERNELS, 1.0)
    return F.conv_transpose2d(cell, st.avg)
