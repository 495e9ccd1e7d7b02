"""The solver state: a frozen dataclass of tensors, one leading batch axis."""

from __future__ import annotations

from dataclasses import dataclass, fields, replace

import torch


@dataclass(frozen=True)
class State:
    """Fields of a batch of ``B`` strips on an ``ny x nx`` node grid.

    Dimensionless units: lengths xi, times tau, energies e_c xi^2 (per unit
    thickness).

    - ``u``: ``[B, 2, ny, nx]`` displacement (u_x, u_y), xi.
    - ``p``: ``[B, 2, ny, nx]`` nodal momentum ``M du/dt`` with the lumped
      mass ``M = dx^2 <f(phi) + residual>`` (xi^3 / tau); zero on held DOF.
    - ``phi``: ``[B, 1, ny, nx]`` phase field, 1 intact, 0 broken.
    - ``force``: ``[B, 2, ny, nx]`` elastic force ``-(e_c/mu) dU_h/du`` at
      (u, phi), in mu xi units (so ``dp/dt = beta^2 force``). Cached like the
      acceleration of velocity Verlet; recomputable from (u, phi).
    - ``rate``: ``[B, 1, ny, nx]`` unconstrained phi-rate
      ``(-dU_h/dphi + dT_h/dphi) / (2 V)`` at (u, p, phi), 1/tau.
    - ``strain``: ``[B, 1, ny-1, nx-1]`` cell-mean strain energy ``<W>_c`` of u
      (mu units), cached for the next step's phi update.
    - ``dissipated``: ``[B]`` cumulative dissipated energy ``int 2 D dt``,
      e_c xi^2.
    """

    u: torch.Tensor
    p: torch.Tensor
    phi: torch.Tensor
    force: torch.Tensor
    rate: torch.Tensor
    strain: torch.Tensor
    dissipated: torch.Tensor

    @property
    def batch(self) -> int:
        """Number of members B."""
        return self.u.shape[0]

    def replace(self, **changes: torch.Tensor) -> State:
        """A copy with some fields replaced."""
        return replace(self, **changes)


STATE_FIELDS: tuple[str, ...] = tuple(f.name for f in fields(State))
"""Names of the State's tensor fields, in declaration order."""
