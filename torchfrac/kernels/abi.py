"""The C ABI of the fused step kernels (C++ ``csrc/fused_step.cpp`` and Triton): what they take, in which order.

Both kernels are checked against these: the State's fields in declaration order with their shapes
(:func:`state_fields`), the scalar constants (:data:`DV_ORDER`, :func:`fused_constants`, :func:`law_constants`),
the per-member constants, the laws they hard-code (:data:`KERNEL_LAWS`) and what they cannot run
(:func:`fused_unsupported`). ``ABI`` is the C++ library's version number (``torchfrac_fused_abi()``), raised with
any change of these layouts. The laws' numbers and constants are torchfrac.materials' (each law carries its
``kernel_id``; :func:`torchfrac.materials.inv_j2_constants`): this module checks them against the layout, it does
not restate them. It depends on the model and the materials, never the other way round.
"""

from __future__ import annotations

import math

import torch

from torchfrac.materials import LAWS, inv_j2_constants
from torchfrac.model import Model
from torchfrac.state import STATE_FIELDS, State

ABI = 4
"""The C++ library's ABI version (``torchfrac_fused_abi()`` must return it)."""

ENTRY_POINTS = ("torchfrac_fused_f32", "torchfrac_fused_f64", "torchfrac_elastic_f32", "torchfrac_elastic_f64",
                "torchfrac_phase_flow_f32", "torchfrac_phase_flow_f64")
"""The C++ library's kernels, each ``int f(const int64_t* iv, const double* dv, void* const* ptrs)`` (0: done)."""

DV_ORDER = ("dt", "inv_dx", "eta", "keep", "keep_h", "half_dt", "dx2", "lap_s", "void_c", "diss_c", "neg_dx",
            "jmin", "jg", "slope0", "c_j2", "c_j3")
"""The scalar constants of the C++ step (``dv[16]``), in order (:func:`fused_constants`' keys)."""

LAW_ORDER = DV_ORDER[-5:]
"""The law's constants (:func:`law_constants`), last in ``dv`` of the fused step and after ``hx, hy`` in that of
the elastic kernel; the kernels take them whatever the law (the linear one reads none)."""


def _kernel_laws() -> dict[str, int]:
    """The laws with a ``kernel_id`` (torchfrac.materials.LAWS), checked against the kernels' law argument: a
    flag (nonzero: the neo-Hookean branch, 0: the linear one), so ids 0 and 1, each at most once."""
    ids = {name: law.kernel_id for name, law in LAWS.items() if law.kernel_id is not None}
    if not set(ids.values()) <= {0, 1} or len(set(ids.values())) != len(ids):
        raise RuntimeError(f"torchfrac.materials.LAWS' kernel ids {ids} do not fit the kernels' law flag (0 or 1)")
    return ids


KERNEL_LAWS: dict[str, int] = _kernel_laws()
"""The laws the fused kernels hard-code, with their law flag (torchfrac.materials.Law.kernel_id)."""

FUSED_MATERIALS = tuple(KERNEL_LAWS)
"""The ``material.elasticity`` values the fused kernels run."""


def fused_unsupported(model: Model) -> str | None:
    """Why the fused step kernels (C++ and Triton) cannot run ``model``, device aside (None if they can).

    They hard-code the two material laws, float32/float64, and one free mask
    and area field shared by the batch, on a grid of at least 2 x 2 nodes.
    """
    if model.dtype not in (torch.float32, torch.float64):
        return f"dtype {model.dtype}"
    if model.elasticity not in FUSED_MATERIALS:
        return f"material.elasticity={model.elasticity!r}"
    g = model.grid
    if g.ny < 2 or g.nx < 2:
        return "a grid of fewer than 2 x 2 nodes"
    if tuple(model.free.shape) != (1, 2, g.ny, g.nx) or tuple(model.area.shape) != (1, 1, g.ny, g.nx):
        return "per-member free masks or areas"
    return None


def law_constants(j_min: float, j_guard: float) -> dict[str, float]:
    """The constants of the regularised 1/J^2 the kernels take, in :data:`LAW_ORDER`: those of
    :func:`torchfrac.materials.inv_j2_constants` (``jmin``, ``jg``, ``slope0``, ``c_j2``, ``c_j3``)."""
    c = inv_j2_constants(j_min, j_guard)
    if tuple(c) != LAW_ORDER:
        raise RuntimeError(f"torchfrac.materials.inv_j2_constants gives {tuple(c)}, the kernels take {LAW_ORDER}")
    return c


def fused_constants(model: Model, dt: float) -> tuple[dict[str, float], dict[str, torch.Tensor]]:
    """The constants both fused kernels take: scalars (Python floats, each kernel casts them to its dtype) and
    per-member tensors ``[B]`` (b2dt = dt/2 beta^2, kin = 1/(2 e_c beta^2), inv_ec = 1/e_c, rem_c = 2 e_c beta^2),
    computed as torchfrac.kernels.staged._Stages and quench_void compute them, so the kernels agree to round-off."""
    d, dx, eta = float(dt), float(model.grid.dx), float(model.residual)
    keep = float(model.phi_keep)
    scalars = {"dt": d, "inv_dx": 1.0 / dx, "eta": eta, "keep": keep, "keep_h": math.sqrt(keep), "half_dt": 0.5 * d,
               "dx2": dx**2, "lap_s": 1.0 / dx**2, "void_c": 2.0 * dx**2 * eta, "diss_c": 2.0 * dx**2 / d,
               "neg_dx": -dx, **law_constants(model.j_min, model.j_guard)}
    ec, beta = model.ec.view(-1), model.beta.view(-1)
    members = {"b2dt": (0.5 * d) * beta**2, "kin": 1.0 / (2.0 * ec * beta**2), "inv_ec": 1.0 / ec,
               "rem_c": 2.0 * ec * beta**2}
    return scalars, members


def state_fields(model: Model, s: State) -> list[torch.Tensor]:
    """The fields of State ``s`` in declaration order, contiguous, after checking them against ``model``.

    For kernels that take raw pointers: every shape, the dtype and the device
    must be the model's; a ValueError names the first field that is not.
    """
    g, b = model.grid, model.ec.shape[0]
    node2, node1 = (b, 2, g.ny, g.nx), (b, 1, g.ny, g.nx)
    shapes = {"u": node2, "p": node2, "phi": node1, "force": node2, "rate": node1,
              "strain": (b, 1, g.ny - 1, g.nx - 1), "dissipated": (b,)}
    out = []
    for k in STATE_FIELDS:
        x = getattr(s, k)
        if tuple(x.shape) != shapes[k] or x.dtype != model.dtype or x.device != model.device:
            raise ValueError(f"State.{k}: {tuple(x.shape)} {x.dtype} on {x.device}; the model needs "
                             f"{shapes[k]} {model.dtype} on {model.device}")
        out.append(x.contiguous())
    return out
