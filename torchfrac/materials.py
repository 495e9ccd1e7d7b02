"""Strain-energy laws W(F) = e_strain / mu and their stress P = dW/dF.

F is given by its four components (any matching shapes). Two laws (:data:`LAWS`,
each a :class:`Law` with the number the fused kernels know it by):

- ``neo_hookean``: the paper's 2D plane-stress incompressible neo-Hookean
  energy ``W = (F:F + 1/J^2 - 3) / 2`` with the J_min regularisation of 1/J^2
  (Supplementary Information) and a guard for inverted cells (below).
- ``linear``: its small-strain quadratic expansion about F = I,
  ``W = |eps|^2 + (tr eps)^2`` (shear modulus mu, in-plane lambda = 2 mu).

Guard: the paper's regularised branch ``8/(det+J_min)^2 - 1/J_min^2`` diverges
again at ``det = -J_min`` and stiffens steeply below J_min. Below
``det = J_guard`` (default J_min/2) 1/J^2 continues linearly with the slope it
has there, so the energy is C^1, finite for every F, and its curvature in det
is bounded (docs/numerics.md). :func:`inv_j2_constants` are its constants, the
ones the fused kernels take (torchfrac.kernels.abi.law_constants).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import torch

from torchfrac.errors import ConfigError

Components = tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]


def inv_j2_constants(j_min: float, j_guard: float = 0.0) -> dict[str, float]:
    """The constants of :func:`inv_j2`: ``jmin``, ``jg``, ``slope0`` = -16/(j_guard + j_min)^3 (the guard's
    slope), ``c_j2`` = 2/j_min^2 and ``c_j3`` = 2/j_min^3, in the order the fused kernels take them."""
    jmin, jg = float(j_min), float(j_guard)
    return {"jmin": jmin, "jg": jg, "slope0": -16.0 / (jg + jmin) ** 3, "c_j2": 2.0 / jmin**2, "c_j3": 2.0 / jmin**3}


def inv_j2(d: torch.Tensor, j_min: float, j_guard: float = 0.0) -> tuple[torch.Tensor, torch.Tensor]:
    """Regularised ``1/J^2`` as a function of ``d = det F``, and its derivative.

    ``1/d^2`` above ``j_min``; the paper's ``8/(d + j_min)^2 - 1/j_min^2`` between
    ``j_guard`` and ``j_min``; below ``j_guard`` (``0 <= j_guard <= j_min``) the
    linear continuation with the slope at ``j_guard`` (the guard). Written as a
    sum of clamped pieces, each constant outside its interval, so no branch
    masks are needed.
    """
    d1 = torch.clamp(d, min=j_min)
    d2 = torch.clamp(d, min=j_guard, max=j_min) + j_min
    inv1 = 1.0 / d1
    inv2 = 1.0 / d2
    c = inv_j2_constants(j_min, j_guard)
    h = inv1 * inv1 + 8.0 * inv2 * inv2 - c["c_j2"] + c["slope0"] * torch.clamp(d - j_guard, max=0.0)
    dh = -2.0 * inv1 * inv1 * inv1 - 16.0 * inv2 * inv2 * inv2 + c["c_j3"]
    return h, dh


def neo_hookean(F11, F12, F21, F22, j_min: float = 0.2, j_guard: float = 0.1, need_stress: bool = True):
    """Regularised neo-Hookean ``W`` and ``P`` (mu units)."""
    d = F11 * F22 - F12 * F21
    h, dh = inv_j2(d, j_min, j_guard)
    W = 0.5 * (F11 * F11 + F12 * F12 + F21 * F21 + F22 * F22 + h - 3.0)
    if not need_stress:
        return W, None
    c = 0.5 * dh
    P = (F11 + c * F22, F12 - c * F21, F21 - c * F12, F22 + c * F11)
    return W, P


def linear(F11, F12, F21, F22, j_min: float = 0.2, j_guard: float = 0.1, need_stress: bool = True):
    """Small-strain energy ``|eps|^2 + (tr eps)^2`` and its stress (mu units)."""
    e11 = F11 - 1.0
    e22 = F22 - 1.0
    e12 = 0.5 * (F12 + F21)
    tr = e11 + e22
    W = e11 * e11 + e22 * e22 + 2.0 * e12 * e12 + tr * tr
    if not need_stress:
        return W, None
    s = 2.0 * e12
    P = (2.0 * e11 + 2.0 * tr, s, s, 2.0 * e22 + 2.0 * tr)
    return W, P


@dataclass(frozen=True)
class Law:
    """A strain-energy law: ``energy(F11, F12, F21, F22, j_min=, j_guard=, need_stress=) -> (W, P)`` and
    ``kernel_id``, the law flag of the fused kernels' integer arguments (torchfrac/kernels/csrc/fused_step.cpp and
    the Triton kernel: nonzero runs their neo-Hookean branch, 0 the linear one); None where no kernel has it."""

    name: str
    energy: Callable
    kernel_id: int | None = None


LAWS: dict[str, Law] = {"neo_hookean": Law("neo_hookean", neo_hookean, kernel_id=1),
                        "linear": Law("linear", linear, kernel_id=0)}
"""The strain-energy laws by name (``material.elasticity``)."""

MATERIALS: dict[str, Callable] = {name: law.energy for name, law in LAWS.items()}
"""The laws' energy functions by name."""


def get_law(name: str) -> Law:
    """Look up a strain-energy law by name (``neo_hookean`` or ``linear``); ConfigError naming the key if unknown."""
    try:
        return LAWS[name]
    except KeyError:
        raise ConfigError(
            f"material.elasticity={name!r} is unknown; allowed: {sorted(LAWS)}"
        ) from None


def get_material(name: str) -> Callable:
    """The energy function of the strain-energy law ``name`` (:func:`get_law`)."""
    return get_law(name).energy


def uniaxial_energy(eps: float, name: str, j_min: float = 0.2) -> float:
    """W of the background state F = diag(1, 1 + eps) (mu units)."""
    t = torch.tensor(float(eps), dtype=torch.float64)
    one = torch.ones((), dtype=torch.float64)
    zero = torch.zeros((), dtype=torch.float64)
    W, _ = get_material(name)(one, zero, zero, one + t, j_min=j_min, need_stress=False)
    return float(W)
