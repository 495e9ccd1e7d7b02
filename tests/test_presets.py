"""Every experiment preset composes and validates (the griffith preset runs in full in test_physics)."""

from pathlib import Path

import pytest

import torchfrac
from torchfrac.config import CONF_DIR, resolve
from torchfrac.geometry import grid_from_lengths

PRESETS = sorted(p.stem for p in (Path(CONF_DIR) / "experiment").glob("*.yaml"))


@pytest.mark.parametrize("name", PRESETS)
def test_preset_composes_and_validates(name):
    cfg = torchfrac.compose([f"experiment={name}"])
    r = resolve(cfg)
    grid = grid_from_lengths(cfg.geometry.H, cfg.geometry.W, cfg.grid.dx)
    assert len(r.members) >= 1 and grid.ny > 20
