"""Every experiment preset composes, validates and runs a few steps (the griffith preset runs in full in
test_physics).

The paper-size presets (6e6 nodes per member) are GPU jobs: their smoke run keeps every key of the preset but
the strip's size (H and W scaled down to a 20 xi strip, the sweep's H list ignored), so that material, geometry
kind, load batch, noise, treadmill and outputs are exercised on CPU in seconds. The `_small` presets run at
their own size. Both start released (no static relaxation, which is tested elsewhere) and stop after two
output intervals of 10 steps."""

from pathlib import Path

import numpy as np
import pytest

import torchfrac
from torchfrac.config import CONF_DIR, resolve
from torchfrac.geometry import grid_from_lengths

PRESETS = sorted(p.stem for p in (Path(CONF_DIR) / "experiment").glob("*.yaml"))
PAPER = {"fig2", "fig3a", "fig3b", "fig4a", "figS2", "figS4", "lefm_control", "f_one", "phase_diagram"}


@pytest.mark.parametrize("name", PRESETS)
def test_preset_composes_and_validates(name):
    cfg = torchfrac.compose([f"experiment={name}"])
    r = resolve(cfg)
    grid = grid_from_lengths(cfg.geometry.H, cfg.geometry.W, cfg.grid.dx)
    assert len(r.members) >= 1 and grid.ny > 20


def test_every_paper_figure_has_a_preset_and_a_small_one():
    for name in PAPER:
        assert name in PRESETS and f"{name}_small" in PRESETS, name
    for name in PAPER:
        cfg = torchfrac.compose([f"experiment={name}"])
        assert cfg.geometry.H > 100 and cfg.grid.dx == 0.21 and cfg.material.beta == 0.28, name


def _smoke_overrides(name: str) -> list[str]:
    cfg = torchfrac.compose([f"experiment={name}"])
    out = [f"experiment={name}", "init=released", "output.progress=false", "output.summary=false",
           "output.interval=0.05", "time.t_end=0.1", "output.snapshot_interval=null", "output.snapshot_times=[]"]
    if name in PAPER:
        W = 120.12 if cfg.geometry.kind == "centered" else 60.06
        out += ["geometry.H=20.37", f"geometry.W={W}", "geometry.end_margin=5.0"]
        if cfg.geometry.kind == "centered":
            out += ["geometry.seed_length=10.0"]
    return out


@pytest.mark.heavy
@pytest.mark.parametrize("name", [p for p in PRESETS if p != "griffith"])
def test_preset_runs_a_few_steps(name):
    ds = torchfrac.simulate(torchfrac.compose(_smoke_overrides(name)))
    cfg = torchfrac.compose([f"experiment={name}"])
    assert ds.sizes["time"] == 3 and ds.sizes["member"] == len(resolve(cfg).members)
    assert np.isfinite(ds.tip_x.values).all() and "regime" in ds
    assert ds.attrs["geometry"] == cfg.geometry.kind and ds.attrs["elasticity"] == cfg.material.elasticity
