"""Uniform square grid of a strip and its stencils.

Nodes carry the fields (phi, u); cells are the squares between four nodes.
Array layout is ``[batch, channel, ny, nx]``: rows are y (increasing with the
row index), columns are x. Lengths are in units of the dissipation-zone size
xi.

Every spatial derivative is a 2x2 convolution (``conv2d``) from nodes to
cells, and every divergence is its exact transpose (``conv_transpose2d`` with
the same kernel), so forces computed with them are exact gradients of the
discrete energy.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F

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

    @staticmethod
    def build(dx: float, dtype: torch.dtype, device: str | torch.device) -> Stencils:
        k = torch.tensor(_EDGE_KERNELS, dtype=torch.float64).unsqueeze(1) / dx
        avg = torch.full((1, 1, 2, 2), 0.25, dtype=torch.float64)
        return Stencils(
            edge1=k.to(dtype=dtype, device=device),
            edge2=torch.cat([k, k]).to(dtype=dtype, device=device),
            avg=avg.to(dtype=dtype, device=device),
        )


def edge_diff(field: torch.Tensor, st: Stencils) -> torch.Tensor:
    """Edge differences ``[B, 4C, ny-1, nx-1]`` of a node field ``[B, C, ny, nx]`` (C = 1 or 2)."""
    c = field.shape[1]
    return F.conv2d(field, st.edge1 if c == 1 else st.edge2, groups=c)


def edge_div(edge: torch.Tensor, st: Stencils) -> torch.Tensor:
    """Exact transpose of :func:`edge_diff`: cell edge values -> node field."""
    c = edge.shape[1] // 4
    return F.conv_transpose2d(edge, st.edge1 if c == 1 else st.edge2, groups=c)


def cell_avg(field: torch.Tensor, st: Stencils) -> torch.Tensor:
    """Average of the four corner nodes of each cell, ``[B, 1, ny-1, nx-1]``."""
    return F.conv2d(field, st.avg)


def cell_avg_T(cell: torch.Tensor, st: Stencils) -> torch.Tensor:
    """Exact transpose of :func:`cell_avg`: each cell gives 1/4 of its value to its corners."""
    return F.conv_transpose2d(cell, st.avg)
