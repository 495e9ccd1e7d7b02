"""Every experiment preset composes and validates; the small ones run a few steps."""

from pathlib import Path

import pytest

import torchfrac
from torchfrac.config import CONF_DIR, resolve
from torchfrac.geometry import grid_from_lengths
from torchfrac.simulation import Simulation

PRESETS = sorted(p.stem for p in (Path(CONF_DIR) / "experiment").glob("*.yaml"))


@pytest.mark.parametrize("name", PRESETS)
def test_preset_composes_and_validates(name):
    cfg = torchfrac.compose([f"experiment={name}"])
    r = resolve(cfg)
    grid = grid_from_lengths(cfg.geometry.H, cfg.geometry.W, cfg.grid.dx)
    assert len(r.members) >= 1 and grid.ny > 20


def test_griffith_preset_steps():
    cfg = torchfrac.compose(["experiment=griffith", "time.t_end=0.05", "output.progress=false"])
    sim = Simulation.from_config(cfg)
    sim.advance(5)
    assert len(sim.members) == 4 and sim.step == 5
