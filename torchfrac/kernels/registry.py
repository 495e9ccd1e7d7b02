"""The step backends: every way this package advances a State, by name (:data:`BACKENDS`).

Each :class:`Backend` names its path (an advance's ``path``, the name the
run's log line gives), the devices it runs on, why it cannot run a model
on a device (:meth:`Backend.available`: a reason, or None) and how to build
it (:meth:`Backend.make`: a one-step function or an ``advance(state, n)``;
:meth:`Backend.advance` always gives the latter). ``make_advance``
(:mod:`torchfrac.kernels.fast`) picks one of them from the ``solver``
settings; tests/test_backends.py checks every one against ``step_fn``.

- ``eager``: :func:`torchfrac.stepper.step_fn`, the reference (any device);
- ``inductor``: the staged step compiled by torch.compile on CPU, in member
  groups for large batches (:mod:`torchfrac.kernels.staged`);
- ``fused``: the fused C++ step on CPU (:mod:`torchfrac.kernels.cpu_kernel`);
- ``triton``: the staged step compiled to Triton on CUDA, replayed in a CUDA graph;
- ``triton-fused``: the fused Triton step on CUDA (EXPERIMENTAL until it has
  run on a GPU; :mod:`torchfrac.kernels.triton_kernel`), in the same CUDA graph loop
  (``FusedTritonStep`` also runs on CPU tensors in Triton's interpreter, which
  is for tests, not a backend).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import torch

from torchfrac.errors import ConfigError
from torchfrac.kernels import build, cpu_kernel, staged
from torchfrac.kernels.abi import fused_unsupported
from torchfrac.kernels.loops import CudaGraphLoop, step_loop
from torchfrac.model import Model
from torchfrac.state import State
from torchfrac.stepper import step_fn

Advance = Callable[[State, int], State]
Step = Callable[[State], State]


@dataclass(frozen=True)
class Backend:
    """One step backend: ``name`` (the advance's ``path``), ``devices`` (the device types it runs on),
    ``summary`` (what it is, in a few words), ``probe`` (why it cannot run a model that is on one of its devices:
    a reason, or None), ``factory`` (the constructor behind :meth:`make`), ``one_step`` (``factory`` gives
    ``step(state)``, else ``advance(state, n)``), ``compiled`` (a fast path), ``cuda_graph`` (its steps may be
    replayed in a CUDA graph) and ``experimental`` (not yet checked on its device)."""

    name: str
    devices: tuple[str, ...]
    summary: str
    probe: Callable[[Model], str | None]
    factory: Callable[[Model, float], Step | Advance]
    one_step: bool
    compiled: bool = True
    cuda_graph: bool = False
    experimental: bool = False

    def available(self, model: Model, device: torch.device | str | None = None) -> str | None:
        """Why this backend cannot run ``model`` on ``device`` (default: the model's), or None where it can."""
        dev = model.device if device is None else torch.device(device)
        if dev.type not in self.devices:
            return f"device {dev.type} (it runs on {', '.join(self.devices)})"
        if dev.type == "cuda" and not torch.cuda.is_available():
            return "no CUDA device here"
        if model.device.type != dev.type:
            return f"the model is on {model.device.type}, not {dev.type}"
        return self.probe(model)

    def make(self, model: Model, dt: float) -> Step | Advance:
        """The backend for ``model`` and ``dt``: ``step(state) -> State`` if :attr:`one_step`, else
        ``advance(state, n_steps) -> State``."""
        return self.factory(model, dt)

    def advance(self, model: Model, dt: float, cuda_graph: bool = True, chunk: int = 16) -> Advance:
        """``advance(state, n_steps) -> State`` with ``path`` and ``compiled``: a one-step backend in a loop, on
        CUDA with ``cuda_graph`` (where the backend allows it) ``chunk`` steps per replayed CUDA graph."""
        run = self.make(model, dt)
        if self.one_step:
            graph = cuda_graph and self.cuda_graph and model.device.type == "cuda"
            run = CudaGraphLoop(run, chunk) if graph else step_loop(run)
        run.path, run.compiled = self.name, self.compiled
        return run


def _always(model: Model) -> str | None:
    return None


def _eager(model: Model, dt: float) -> Step:
    return lambda s: step_fn(model, s, dt)


def _compiler(kind: str) -> Callable[[Model], str | None]:
    def probe(model: Model) -> str | None:
        if staged.compile_available(kind):
            return None
        return "no C++ compiler for torch.compile" if kind == "cpu" else "no Triton for torch.compile"

    return probe


def _fused_probe(model: Model) -> str | None:
    why = fused_unsupported(model)
    if why is None and not build.available():
        why = "the C++ library cannot be built or loaded here (see the log)"
    return why


def _triton_fused_probe(model: Model) -> str | None:
    try:
        from torchfrac.kernels import triton_kernel
    except ImportError as e:
        return f"Triton cannot be imported ({e})"
    return triton_kernel.unsupported(model)


def _inductor(model: Model, dt: float) -> Advance:
    return staged.inductor_advance(model, dt)


def _fused(model: Model, dt: float) -> Advance:
    return cpu_kernel.FusedAdvance(model, dt)


def _triton(model: Model, dt: float) -> Step:
    return staged.compiled_step(model, dt)


def _triton_fused(model: Model, dt: float) -> Step:
    from torchfrac.kernels import triton_kernel

    return triton_kernel.FusedTritonStep(model, dt)


BACKENDS: dict[str, Backend] = {b.name: b for b in (
    Backend("eager", ("cpu", "cuda"), "step_fn, the reference (eager torch)", _always, _eager, one_step=True,
            compiled=False),
    Backend("inductor", ("cpu",), "the staged step, torch.compile'd (Inductor C++), member groups",
            _compiler("cpu"), _inductor, one_step=False),
    Backend("fused", ("cpu",), "the fused C++ step (csrc/fused_step.cpp)", _fused_probe, _fused,
            one_step=False),
    Backend("triton", ("cuda",), "the staged step, torch.compile'd (Triton), in a CUDA graph", _compiler("cuda"),
            _triton, one_step=True, cuda_graph=True),
    Backend("triton-fused", ("cuda",), "the fused Triton step, in a CUDA graph", _triton_fused_probe, _triton_fused,
            one_step=True, cuda_graph=True, experimental=True),
)}
"""The step backends by name (= the advance's ``path``)."""


def get(name: str) -> Backend:
    """The backend ``name``; ConfigError listing the names otherwise."""
    try:
        return BACKENDS[name]
    except KeyError:
        raise ConfigError(f"unknown step backend {name!r}; registered: {', '.join(BACKENDS)}") from None
