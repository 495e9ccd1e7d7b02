"""What the ``torchfrac`` subcommands share."""

from __future__ import annotations

import sys
from pathlib import Path

import xarray as xr

from torchfrac.output.collect import MergeError, StreamError, find_runs, open_run


def open_one(arg: str, prog: str) -> tuple[Path, xr.Dataset] | None:
    """The run ``arg`` names (a run.nc, a run directory or a run.partial.nc) and its Dataset; None, with the
    reason on stderr under ``prog``'s name, where it cannot be read."""
    try:
        path = find_runs([arg])[0]
        return path, open_run(path)
    except (MergeError, StreamError) as e:
        print(f"{prog}: {e}", file=sys.stderr)
        return None
