"""``advance(state, n_steps) -> State`` from a one-step function: a plain loop, or CUDA-graph replay."""

from __future__ import annotations

from collections.abc import Callable

import torch

from torchfrac.state import STATE_FIELDS, State


def step_loop(step: Callable[[State], State]) -> Callable[[State, int], State]:
    """``advance(state, n_steps)`` that applies the one-step function ``step`` ``n_steps`` times."""
    def run(s: State, n: int) -> State:
        for _ in range(int(n)):
            s = step(s)
        return s

    return run


class CudaGraphLoop:
    """``chunk`` compiled steps captured in one ``torch.cuda.CUDAGraph`` and replayed (CUDA only).

    The captured graph ends by copying its result into its own static input,
    so replays chain without host work; a remainder of ``n_steps % chunk``
    runs as plain compiled calls.
    """

    def __init__(self, step: Callable[[State], State], chunk: int):
        self.step = step
        self.chunk = max(1, int(chunk))
        self.graph = None
        self.static: State | None = None

    def _capture(self, s: State) -> None:
        self.static = State(**{k: getattr(s, k).clone() for k in STATE_FIELDS})
        side = torch.cuda.Stream()
        side.wait_stream(torch.cuda.current_stream())
        with torch.cuda.stream(side):  # compile and allocate outside the capture
            x = self.static
            for _ in range(2):
                x = self.step(x)
        torch.cuda.current_stream().wait_stream(side)
        self.graph = torch.cuda.CUDAGraph()
        with torch.cuda.graph(self.graph):
            x = self.static
            for _ in range(self.chunk):
                x = self.step(x)
            for k in STATE_FIELDS:
                getattr(self.static, k).copy_(getattr(x, k))

    def __call__(self, s: State, n_steps: int) -> State:
        full, rest = divmod(int(n_steps), self.chunk)
        if full:
            if self.graph is None or any(getattr(s, k).shape != getattr(self.static, k).shape for k in STATE_FIELDS):
                self._capture(s)
            for k in STATE_FIELDS:
                getattr(self.static, k).copy_(getattr(s, k))
            for _ in range(full):
                self.graph.replay()
            s = State(**{k: getattr(self.static, k).clone() for k in STATE_FIELDS})
        for _ in range(rest):
            s = self.step(s)
        return s
