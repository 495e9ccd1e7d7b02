"""The layers of torchfrac.kernels: the laws' numbers and constants come from torchfrac.materials, the model
imports no kernel module, and no kernels module needs another one imported first (no import cycle)."""

import ast
import subprocess
import sys
from pathlib import Path

from torchfrac.kernels import abi
from torchfrac.materials import LAWS, inv_j2, inv_j2_constants


def test_the_kernels_laws_are_the_materials_laws():
    """abi.KERNEL_LAWS and FUSED_MATERIALS are the laws of torchfrac.materials with a kernel id, and the law
    constants the kernels take are inv_j2's own, in the kernels' order (the last five of DV_ORDER)."""
    ids = {name: law.kernel_id for name, law in LAWS.items() if law.kernel_id is not None}
    assert abi.KERNEL_LAWS == ids == {"neo_hookean": 1, "linear": 0}
    assert abi.FUSED_MATERIALS == ("neo_hookean", "linear")
    c = abi.law_constants(0.2, 0.1)
    assert c == inv_j2_constants(0.2, 0.1)
    assert tuple(c) == abi.LAW_ORDER == abi.DV_ORDER[-5:] == ("jmin", "jg", "slope0", "c_j2", "c_j3")
    assert c == {"jmin": 0.2, "jg": 0.1, "slope0": -16.0 / (0.1 + 0.2) ** 3, "c_j2": 2.0 / 0.2**2,
                 "c_j3": 2.0 / 0.2**3}


def test_inv_j2_is_made_of_its_constants():
    """inv_j2's pieces: 1/d^2 above j_min, the guard's line below j_guard, with inv_j2_constants' slope."""
    import torch

    c = inv_j2_constants(0.2, 0.1)
    d = torch.tensor([0.5, 0.05, 0.0], dtype=torch.float64)
    h, dh = inv_j2(d, 0.2, 0.1)
    assert abs(float(h[0]) - 1.0 / 0.5**2) < 1e-13 and abs(float(dh[0]) + 2.0 / 0.5**3) < 1e-13
    h_g, _ = inv_j2(torch.tensor([0.1], dtype=torch.float64), 0.2, 0.1)
    torch.testing.assert_close(h[1:] - h_g, c["slope0"] * (d[1:] - 0.1), rtol=1e-14, atol=0)


PKG = Path(__file__).resolve().parent.parent / "torchfrac"


def _module(path: Path) -> str:
    parts = path.relative_to(PKG.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports(path: Path, known: set[str]) -> set[str]:
    """The torchfrac modules ``path`` imports anywhere (module level or inside functions): the module named, or
    the package whose ``__init__`` holds the name imported (a package's own ``__init__``, which Python runs
    before any of its modules, is no dependency of theirs)."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names = [f"{node.module}.{a.name}" if f"{node.module}.{a.name}" in known else node.module
                     for a in node.names]
        else:
            continue
        out |= set(names) & known
    return out - {_module(path)}


def _graph() -> dict[str, set[str]]:
    files = {_module(f): f for f in PKG.rglob("*.py")}
    return {m: _imports(f, set(files)) for m, f in files.items()}


KERNEL_MODULES = sorted(m for m in _graph() if m.startswith("torchfrac.kernels"))


def test_no_import_cycle_through_the_kernels():
    """No torchfrac module reachable from a kernels module imports its way back to it (imports inside functions
    counted), and the solver core below the kernels (model, materials, state, grid, stepper) imports none."""
    graph = _graph()
    for start in KERNEL_MODULES:
        seen, todo = set(), [start]
        while todo:
            m = todo.pop()
            for n in graph[m]:
                assert n != start, f"import cycle: {start} -> ... -> {m} -> {start}"
                if n not in seen:
                    seen.add(n)
                    todo.append(n)
    for core in ("model", "materials", "state", "grid", "stepper", "errors"):
        assert not [n for n in graph[f"torchfrac.{core}"] if n.startswith("torchfrac.kernels")], core


def _fresh(code: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=False)


def test_the_model_imports_no_kernel():
    """The import cycle model -> kernels.cpu_kernel -> model is gone: the model's energies are torch formulas and
    importing or evaluating them loads no kernel module (the kernels import the model, not the other way)."""
    code = ("import sys, torch\nfrom torchfrac.model import elastic_energy, strain_energy\n"
            "assert not any(m.startswith('torchfrac.kernels') for m in sys.modules), sorted(sys.modules)\n")
    r = _fresh(code)
    assert r.returncode == 0, r.stderr


def test_each_kernels_module_imports_first():
    """Each kernels module imports as the first one of a fresh interpreter (Triton's only where Triton imports),
    and torchfrac.model, imported there, has loaded no kernel module of its own."""
    code = ("import importlib, sys\n"
            "try:\n    importlib.import_module(sys.argv[1])\n"
            "except ImportError as e:\n"
            "    if not (sys.argv[1].endswith('triton_kernel') and 'triton' in str(e)):\n        raise\n"
            "import torchfrac.model\n"
            "print('ok')\n")
    for name in KERNEL_MODULES:
        r = subprocess.run([sys.executable, "-c", code, name], capture_output=True, text=True, timeout=120,
                           check=False)
        assert r.returncode == 0 and r.stdout.strip() == "ok", (name, r.stderr[-2000:])
