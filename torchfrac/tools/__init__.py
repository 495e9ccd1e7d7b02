"""The ``torchfrac`` command: the user tools as subcommands (``torchfrac collect``, ``torchfrac figures``, ...).

Each subcommand is a module here with ``main(argv) -> int`` (its own argparse, ``torchfrac NAME --help``), so that
tests and other code call it directly. ``torchfrac run ...`` is ``torchfrac-run ...`` (the Hydra app,
torchfrac.cli). Modules are imported only when their subcommand runs: ``torchfrac --help`` imports no torch.
"""

from __future__ import annotations

import importlib
import sys

COMMANDS: dict[str, tuple[str, str]] = {
    "run": ("torchfrac.cli", "run a simulation (the Hydra app, as torchfrac-run; config overrides as arguments)"),
    "collect": ("torchfrac.tools.collect", "merge the run.nc of a sweep (or of several runs) along member"),
    "figures": ("torchfrac.tools.figures", "the paper's figures and the regime map from run files, as PNG"),
    "replot": ("torchfrac.tools.replot", "redraw a run's PNG and print its summary table"),
    "movie": ("torchfrac.tools.movie", "a movie of a run's snapshots in the deformed frame"),
    "phase-diagram": ("torchfrac.tools.phase_diagram", "the regime map of a sweep, one panel per H"),
    "ensemble": ("torchfrac.tools.ensemble", "how often each regime occurs over a noise-seed ensemble"),
    "compare": ("torchfrac.tools.compare", "one member across runs of other numerics: regime, v, y, energy"),
    "budget": ("torchfrac.tools.budget", "where a run's energy went per unit advance: the crack's take, the fields"),
}
"""Subcommand -> (module, one-line help)."""


def usage() -> str:
    width = max(map(len, COMMANDS))
    lines = ["usage: torchfrac COMMAND [ARGS ...]   (torchfrac COMMAND --help for its arguments)", "", "commands:"]
    lines += [f"  {name:<{width}}  {text}" for name, (_, text) in COMMANDS.items()]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Dispatch ``torchfrac COMMAND ARGS``; returns the exit status."""
    argv = sys.argv[1:] if argv is None else list(argv)
    if not argv or argv[0] in ("-h", "--help", "help"):
        print(usage())
        return 0 if argv else 2
    name, rest = argv[0], argv[1:]
    if name not in COMMANDS:
        print(f"torchfrac: unknown command {name!r}\n\n{usage()}", file=sys.stderr)
        return 2
    module = importlib.import_module(COMMANDS[name][0])
    if name == "run":  # Hydra reads sys.argv itself
        sys.argv = ["torchfrac-run", *rest]
        module.main()
        return 0
    return int(module.main(rest) or 0)
