"""The switch between the step's paths: ``make_advance(model, dt, mode, cpu_kernel=..., cuda_kernel=...)``.

It returns ``advance(state, n_steps) -> State`` built by one of the step
backends of :mod:`torchfrac.kernels.registry` (its ``path`` names it):

- ``mode="false"``: ``eager``, the :func:`torchfrac.stepper.step_fn` loop.
- ``mode="true"``: the fast path. On CPU ``fused``, the fused C++ kernel
  (:mod:`torchfrac.kernels.cpu_kernel`, ``cpu_kernel="fused"``, the default)
  where it can be built and supports the model; otherwise, or with
  ``cpu_kernel="inductor"``, ``inductor``: the compiled staged step
  (:mod:`torchfrac.kernels.staged`), where batches of more than
  ``CPU_GROUP_NODES`` member-nodes run in member groups. On CUDA
  ``triton``, the staged step compiled to Triton with the ``n_steps`` loop
  captured in a CUDA graph (replayed for every full chunk of steps), or
  with ``cuda_kernel="fused"`` ``triton-fused``, the fused Triton kernel
  (:mod:`torchfrac.kernels.triton_kernel`, EXPERIMENTAL) in the same loop.
- ``mode="auto"``: the fused kernel on CPU wherever it is usable (it builds
  once per machine in 10-20 s and is then loaded in milliseconds); else
  compiled on CUDA, and on CPU for batches of at least
  ``AUTO_CPU_MIN_CELLS`` members x cells or runs of at least
  ``AUTO_CPU_MIN_WORK`` member-cell-steps (where Inductor's compile time,
  20-30 s, is repaid); eager otherwise, and eager (with a warning) if the
  fast path fails on its first call (docs/performance.md).

Every advance has ``compiled`` (fast path or not) and ``path`` (``eager``,
``fused``, ``inductor``, ``triton`` or ``triton-fused``). The staged step,
its compiled forms and the loops are re-exported here from
:mod:`torchfrac.kernels.staged` and :mod:`torchfrac.kernels.loops`.
"""

from __future__ import annotations

import logging
from collections.abc import Callable

from torchfrac.errors import ConfigError
from torchfrac.kernels import registry
from torchfrac.kernels.loops import CudaGraphLoop, step_loop
from torchfrac.kernels.staged import (
    CPU_GROUP_NODES,
    RECOMPILE_LIMIT,
    _Compiled,
    _Grouped,
    _Stages,
    compile_available,
    compiled_step,
    cpu_groups,
    run_stages,
    staged_step,
)
from torchfrac.model import Model
from torchfrac.state import State

__all__ = [
    "AUTO_CPU_MIN_CELLS",
    "AUTO_CPU_MIN_WORK",
    "CPU_GROUP_NODES",
    "CPU_KERNELS",
    "CUDA_KERNELS",
    "MODES",
    "RECOMPILE_LIMIT",
    "STAGED",
    "CudaGraphLoop",
    "_Compiled",
    "_Grouped",
    "_Stages",
    "compile_available",
    "compiled_step",
    "cpu_groups",
    "fast_backend",
    "fused_usable",
    "make_advance",
    "resolve_mode",
    "run_stages",
    "staged_step",
    "step_loop",
]

MODES = ("auto", "true", "false")
CPU_KERNELS = ("fused", "inductor")
CUDA_KERNELS = ("staged", "fused")
STAGED = {"cpu": "inductor", "cuda": "triton"}
"""The backend of the compiled staged step on each device type."""
log = logging.getLogger("torchfrac")

AUTO_CPU_MIN_CELLS = 256 * 256
AUTO_CPU_MIN_WORK = 1.0e8


def fused_usable(model: Model, cpu_kernel: str = "fused") -> bool:
    """Whether ``model`` runs on the fused CPU kernel: selected, supported, and buildable here."""
    if cpu_kernel not in CPU_KERNELS:
        raise ConfigError(f"solver.cpu_kernel={cpu_kernel!r} is unknown; allowed: {', '.join(CPU_KERNELS)}")
    return cpu_kernel == "fused" and registry.get("fused").available(model) is None


def _staged_available(model: Model) -> bool:
    """Whether the compiled staged step (``inductor`` on CPU, ``triton`` on CUDA) can run ``model`` here."""
    name = STAGED.get(model.device.type)
    return name is not None and registry.get(name).available(model) is None


def resolve_mode(mode: str, model: Model, n_steps: int | None = None, cpu_kernel: str = "fused") -> bool:
    """``True`` if ``mode`` (auto | true | false) selects a fast path for ``model``.

    ``auto``: the fused CPU kernel wherever :func:`fused_usable`; else compiled
    on CUDA, and on CPU (Inductor) for batches of at least
    ``AUTO_CPU_MIN_CELLS`` members x cells, where the compiled step was several
    times faster than eager (docs/performance.md), or when the run's
    ``n_steps`` make at least ``AUTO_CPU_MIN_WORK`` member-cell-steps (the
    default run: 3e8); below that eager (no compile time).
    """
    if mode not in MODES:
        raise ConfigError(f"solver.compile={mode!r} is unknown; allowed: {', '.join(MODES)}")
    dev = model.device
    if mode == "false":
        return False
    if fused_usable(model, cpu_kernel):
        return True
    if mode == "true":
        if not _staged_available(model):
            raise ConfigError(f"solver.compile=true but torch.compile has no backend for device {dev.type!r} here "
                             "(no C++ compiler on CPU / no Triton on CUDA); use solver.compile=auto or false")
        return True
    if not _staged_available(model):
        return False
    cells = model.ec.shape[0] * model.grid.n_cells
    return dev.type == "cuda" or cells >= AUTO_CPU_MIN_CELLS or (n_steps is not None and
                                                                 cells * n_steps >= AUTO_CPU_MIN_WORK)


def _cuda_backend(model: Model, cuda_kernel: str) -> str:
    """The CUDA fast path's backend: ``triton-fused`` where selected and available (with the EXPERIMENTAL
    warning), else ``triton`` (with a warning saying why, where ``fused`` was selected)."""
    if cuda_kernel == "fused":
        why = registry.get("triton-fused").available(model)
        if why is None:
            log.warning("solver.cuda_kernel=fused is EXPERIMENTAL: the fused Triton kernel is checked against "
                        "step_fn in Triton's interpreter only and has never run on a GPU; check it first with "
                        "scripts/benchmarks/gpu_check.sh (the default cuda_kernel=staged is the tested path)")
            return "triton-fused"
        log.warning("solver.cuda_kernel=fused is unavailable (%s); using the staged step", why)
    return "triton"


def _cuda_step(model: Model, dt: float, cuda_kernel: str) -> tuple[Callable[[State], State], str]:
    """The one-step function of the CUDA fast path and its name (``triton`` or ``triton-fused``)."""
    name = _cuda_backend(model, cuda_kernel)
    return registry.get(name).make(model, dt), name


def fast_backend(model: Model, cpu_kernel: str = "fused", cuda_kernel: str = "staged") -> str:
    """The name of the fast path ``make_advance`` builds for ``model`` (once :func:`resolve_mode` chose one):
    ``fused`` where :func:`fused_usable`, else ``triton`` or ``triton-fused`` on CUDA, else ``inductor``."""
    if fused_usable(model, cpu_kernel):
        return "fused"
    if model.device.type == "cuda":
        return _cuda_backend(model, cuda_kernel)
    return "inductor"


def make_advance(model: Model, dt: float, mode: str = "auto", cuda_graph: bool = True,
                 chunk: int = 16, n_steps: int | None = None,
                 cpu_kernel: str = "fused", cuda_kernel: str = "staged") -> Callable[[State, int], State]:
    """``advance(state, n_steps) -> State`` for ``model`` and ``dt``, eager or a fast path (see module doc).

    ``n_steps`` (optional) is the run's total step count, used by ``auto``;
    ``cpu_kernel`` (fused | inductor) picks the CPU fast path, ``cuda_kernel``
    (staged | fused) the CUDA one: the nine compiled stages, or the fused
    Triton kernel of :mod:`torchfrac.kernels.triton_kernel` (one kernel per step; not
    yet the default, as it has not been timed on a GPU). On CUDA with
    ``cuda_graph`` either captures ``chunk`` steps in one CUDA graph (static
    input/output buffers, replayed; the remainder runs uncaptured). The
    returned state owns its tensors. With ``auto``, a fast path that fails on
    its first call falls back to eager with a warning.
    """
    if cuda_kernel not in CUDA_KERNELS:
        raise ConfigError(f"solver.cuda_kernel={cuda_kernel!r} is unknown; allowed: {', '.join(CUDA_KERNELS)}")
    eager = registry.get("eager").advance(model, dt)
    if not resolve_mode(mode, model, n_steps, cpu_kernel):
        return eager
    name = fast_backend(model, cpu_kernel, cuda_kernel)
    run = registry.get(name).advance(model, dt, cuda_graph=cuda_graph, chunk=chunk)
    return run if mode == "true" else _EagerOnFailure(run, eager)


class _EagerOnFailure:
    """The compiled loop, replaced for good by the eager one if its first call (the compile) raises."""

    def __init__(self, run: Callable[[State, int], State], eager: Callable[[State, int], State]):
        self.run, self.eager, self.tried = run, eager, False
        self.compiled, self.path = True, run.path

    def __call__(self, s: State, n: int) -> State:
        if self.tried:
            return self.run(s, n)
        try:
            out = self.run(s, n)
        except Exception as e:  # noqa: BLE001 - any compile failure: the step is pure, rerun s eagerly
            log.warning("solver.compile=auto: compiling the step failed (%s: %s); running eager",
                        type(e).__name__, str(e).splitlines()[0] if str(e) else "")
            self.run, self.compiled, self.path = self.eager, False, "eager"
            out = self.run(s, n)
        self.tried = True
        return out
