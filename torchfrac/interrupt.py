"""SIGINT/SIGTERM as a request to stop at the next output interval (checkpoint written, files closed)."""

from __future__ import annotations

import logging
import signal
import threading
from types import FrameType
from typing import Self

log = logging.getLogger("torchfrac")

SIGNALS = (signal.SIGINT, signal.SIGTERM)


class StopOnSignals:
    """Context manager: the first SIGINT/SIGTERM sets :attr:`received` (the signal number) instead of killing
    the process; a second one stops at once (``KeyboardInterrupt``). Outside the main thread it does nothing.
    ``when`` says in the log when the stop comes."""

    def __init__(self, when: str = "at the end of this output interval (checkpoint and files are written)") -> None:
        self.received: int | None = None
        self.when = when
        self._old: dict[int, object] = {}

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        if self.received is not None:
            raise KeyboardInterrupt(f"second {signal.Signals(signum).name}: stopping at once")
        self.received = signum
        log.warning("%s received: stopping %s; send it again to stop at once", signal.Signals(signum).name,
                    self.when)

    def __enter__(self) -> Self:
        if threading.current_thread() is threading.main_thread():
            for s in SIGNALS:
                self._old[s] = signal.signal(s, self._handle)
        return self

    def __exit__(self, *exc: object) -> None:
        for s, old in self._old.items():
            signal.signal(s, old)
        self._old.clear()

    @property
    def name(self) -> str | None:
        """``SIGINT`` / ``SIGTERM`` once received."""
        return None if self.received is None else signal.Signals(self.received).name
