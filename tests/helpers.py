"""Small builders shared by the physics tests, and a loader for the scripts/ modules."""

from __future__ import annotations

import importlib.util
import os
import platform
import sys
from pathlib import Path

import pytest
import torch

from torchfrac.geometry import (
    background_strain,
    ec_over_mu,
    free_mask,
    grid_from_lengths,
    seed_crack_phi,
    stretched_u,
)
from torchfrac.model import make_model
from torchfrac.relax import relax
from torchfrac.stepper import init_fn


def strip(H=8.4, W=16.8, dx=0.21, G=2.6, ell0=0.29, beta=0.28, tip=0.5, dtype=torch.float64, relax_u=True,
          elasticity="neo_hookean", mass="degraded", relax_tol=1e-8):
    """A cracked, stretched strip: (model, state, grid); u relaxed to ``relax_tol`` with the seed phi held."""
    grid = grid_from_lengths(H, W, dx)
    Gs = G if isinstance(G, (list, tuple)) else [G]
    eps = [background_strain(g, ell0, grid.H, elasticity) for g in Gs]
    B = len(Gs)
    m64 = make_model(grid, [ec_over_mu(ell0)] * B, [beta] * B, elasticity=elasticity, mass=mass,
                     free=free_mask(grid, torch.float64, "cpu"))
    phi = torch.from_numpy(seed_crack_phi(grid, tip * grid.W)).expand(B, 1, -1, -1).clone()
    u = stretched_u(grid, torch.tensor(eps, dtype=torch.float64))
    if relax_u:
        u, _ = relax(m64, u, phi, tol=relax_tol)
    m = make_model(grid, [ec_over_mu(ell0)] * B, [beta] * B, elasticity=elasticity, mass=mass,
                   free=free_mask(grid, dtype, "cpu"), dtype=dtype)
    s = init_fn(m, u.to(dtype), torch.zeros_like(u, dtype=dtype), phi.to(dtype))
    return m, s, grid


def kernels_required() -> bool:
    """Whether a fast path that cannot be built fails the suite instead of skipping its tests.

    True under CI (``CI=true``, as .ci/run sets it) or with ``TORCHFRAC_REQUIRE_KERNELS=1``; then the fused
    CPU kernel must build (its tests fail with the compiler's message), torch.compile must find a C++
    compiler, and Triton (in the ``test`` extra on Linux x86_64) and compliance-checker (the CF checker of
    tests/test_cf.py, in the ``test`` extra) must import.
    """
    if os.environ.get("TORCHFRAC_REQUIRE_KERNELS", "").strip() in ("1", "true", "yes"):
        return True
    return os.environ.get("CI", "").strip().lower() in ("1", "true", "yes")


def triton_expected() -> bool:
    """Whether the ``test`` extra installs Triton on this platform (its marker in pyproject.toml)."""
    return platform.system() == "Linux" and platform.machine() == "x86_64"


def require_or_skip(ok: bool, what: str, why: str = "") -> None:
    """Skip the calling test when ``what`` is missing here, or fail it when :func:`kernels_required`."""
    if ok:
        return
    msg = f"{what} is not available here" + (f": {why}" if why else "")
    if kernels_required():
        pytest.fail(msg + " (required: CI=true or TORCHFRAC_REQUIRE_KERNELS=1)", pytrace=False)
    pytest.skip(msg)


def import_triton():
    """The triton module; skip without it, fail without it when kernels are required on a platform that has it."""
    try:
        import triton
    except ImportError as e:
        require_or_skip(not triton_expected(), "triton", str(e))
        pytest.skip(f"triton is not available on {platform.system()} {platform.machine()}")
    return triton


def import_compliance_checker():
    """compliance_checker.runner (the IOOS CF checker, in the ``test`` extra); skip without it, fail without it
    when :func:`kernels_required` (CI)."""
    try:
        from compliance_checker import runner
    except ImportError as e:
        require_or_skip(False, "compliance-checker (the test extra)", str(e))
    return runner


SCRIPTS = Path(__file__).resolve().parent.parent / "scripts"


def script_path(name: str) -> Path:
    """``scripts/<name>.py``, ``scripts/studies/<name>.py`` or ``scripts/benchmarks/<name>.py``."""
    for folder in (SCRIPTS, SCRIPTS / "studies", SCRIPTS / "benchmarks"):
        if (folder / f"{name}.py").is_file():
            return folder / f"{name}.py"
    raise FileNotFoundError(f"no script {name}.py under {SCRIPTS}")


def load_script(name: str):
    """Import a script (:func:`script_path`) as a module, its folder on sys.path for its sibling imports, as
    when it runs."""
    path = script_path(name)
    if str(path.parent) not in sys.path:
        sys.path.insert(0, str(path.parent))
    spec = importlib.util.spec_from_file_location(f"_script_{name}", path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # dataclasses look their module up there
    spec.loader.exec_module(mod)
    return mod
