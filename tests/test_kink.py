"""The kink study (issue 43): the path perturbation, the excursion's growth rate, and the study on a tiny strip."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

import torchfrac
from torchfrac.analysis.kink import WINDOW, envelopes, excursion_growth, kick_response, own_wiggle_history
from torchfrac.diagnostics.tip import tip_position
from torchfrac.geometry.perturb import kink, kink_profile, remap_rows
from torchfrac.simulation import Simulation
from torchfrac.stepper import init_fn

ROOT = Path(__file__).resolve().parent.parent
TINY = ["output.progress=false", "geometry=treadmill", "geometry.H=10.29", "geometry.W=20.37",
        "load.G0_over_Gamma0=1.3", "geometry.end_margin=3", "dtype=float64"]


def test_remap_rows_moves_a_field_by_whole_and_fractional_rows():
    f = torch.arange(2 * 1 * 8 * 3, dtype=torch.float64).view(2, 1, 8, 3)
    two = remap_rows(f, torch.full((1, 1, 8, 3), 2.0, dtype=torch.float64))
    assert torch.equal(two[..., 2:, :], f[..., :-2, :]) and torch.equal(two[..., :2, :], f[..., :1, :].expand_as(two[..., :2, :]))
    half = remap_rows(f, torch.full((1, 1, 8, 3), 0.5, dtype=torch.float64))
    assert torch.allclose(half[..., 1:, :], 0.5 * (f[..., 1:, :] + f[..., :-1, :]))
    assert torch.equal(remap_rows(f, torch.zeros(1, 1, 8, 3, dtype=torch.float64)), f)


@pytest.fixture(scope="module")
def running() -> Simulation:
    sim = Simulation.from_config(torchfrac.compose([*TINY, "time.t_end=30", "output.checkpoint_interval=null"]))
    sim.run()
    return sim


def test_kink_moves_the_tip_sideways_and_leaves_the_far_field_grips_and_wake(running):
    sim = running
    tx, ty = tip_position(sim.state.phi, sim.grid.dx, -0.5 * sim.grid.H)
    same = kink(sim.model, sim.state, sim.grid, tx, 0.0)
    ref = init_fn(sim.model, sim.state.u, sim.state.p, sim.state.phi, sim.state.dissipated)
    for name in ("u", "p", "phi", "force", "rate", "strain"):
        assert torch.equal(getattr(same, name), getattr(ref, name)), name
    offset = 0.42
    moved = kink(sim.model, sim.state, sim.grid, tx, offset)
    tx2, ty2 = tip_position(moved.phi, sim.grid.dx, -0.5 * sim.grid.H)
    assert float(ty2[0] - ty[0]) == pytest.approx(offset, abs=0.1)
    assert float(tx2[0]) == pytest.approx(float(tx[0]), abs=sim.grid.dx)
    x, y = sim.grid.coords()
    far = (x < float(tx[0]) - 4.0 - 1e-9) | (x > float(tx[0]) + 4.0 + 1e-9)
    assert torch.equal(moved.phi[..., far], sim.state.phi[..., far]) and torch.equal(moved.u[..., far], sim.state.u[..., far])
    rows = y.abs() >= sim.grid.H / 4
    assert torch.equal(moved.u[..., rows, :], sim.state.u[..., rows, :])  # the grips and the far field
    held = sim.model.free == 0
    assert torch.equal(moved.u[held.expand_as(moved.u)], sim.state.u[held.expand_as(moved.u)])
    assert torch.equal(moved.dissipated, sim.state.dissipated)
    prof = kink_profile(sim.grid, tx, offset, 4.0, 2.0)
    assert float(prof.max()) == pytest.approx(offset) and float(prof.min()) == 0.0


def test_excursion_growth_reads_the_rate_of_a_known_envelope():
    d = np.linspace(100.0, 400.0, 3001)
    for rate in (-0.02, 0.01):
        y = 0.3 * np.exp(rate * (d - 100.0)) * np.sin(2 * np.pi * d / 15.0) + 1.0
        g = excursion_growth(d, y, 100.0, 1.0, 20.0)
        assert g["rate"] == pytest.approx(rate, rel=0.1), g
        assert g["verdict"] == ("decays" if rate < 0 else "grows")
    flat = excursion_growth(d, 1.0 + 0.2 * np.sin(2 * np.pi * d / 15.0), 100.0, 1.0, 20.0)
    assert flat["verdict"] == "flat" and abs(flat["rate"]) < 1e-3
    short = excursion_growth(d[:10], d[:10] * 0, 100.0, 0.0, 20.0)
    assert short["verdict"] == "too short" and math.isnan(short["rate"])
    # kicked 0.5 xi, the path settles on a new line 0.2 xi off with a dying wiggle: decays, offset 0.2
    y = 0.2 + 0.3 * np.exp(-(d - 100.0) / 5.0) + 0.05 * np.exp(-(d - 100.0) / 40.0) * np.sin(2 * np.pi * d / 15.0)
    g = excursion_growth(d, y, 100.0, 0.0, 20.0)
    assert g["verdict"] == "decays" and g["offset"] == pytest.approx(0.2, abs=0.01)
    assert g["rate"] == pytest.approx(-1 / 40.0, rel=0.15) and g["kick_window"] > g["initial"] > g["final"]


def test_the_kink_study_runs_on_from_a_checkpoint_with_and_without_sponges(tmp_path):
    run = tmp_path / "run"
    torchfrac.simulate(torchfrac.compose([*TINY, "time.t_end=30", "output.checkpoint_interval=null",
                                          f"output.path={run / 'run.nc'}", "output.plot=false"]))
    for extra, name in (([], "kink"), (["--no-sponge"], "kink_nosponge")):
        out = tmp_path / name
        r = subprocess.run([sys.executable, str(ROOT / "scripts" / "studies" / "kink.py"), str(run), "--offset", "0.42",
                            "--run-for", "10", "--out", str(out), *extra], capture_output=True, text=True,
                           timeout=600, check=False)
        assert r.returncode == 0, r.stderr[-3000:]
        info = json.loads((out / "kink.json").read_text())
        m = info["members"][0]
        assert info["sponge"] is (name == "kink") and m["t_kick"] == pytest.approx(30.0)
        assert m["tip_y_after"] - m["tip_y_before"] == pytest.approx(0.42, abs=0.1)
        assert m["verdict"] in ("decays", "grows", "flat", "too short") and "rate" in m and "offset" in m
    before = json.loads((tmp_path / "kink" / "kink.json").read_text())
    cmd = [sys.executable, str(ROOT / "scripts" / "studies" / "kink.py"), "--reanalyse", "--out", str(tmp_path / "kink")]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=300, check=False)
    assert r.returncode == 0, r.stderr[-3000:]
    assert json.loads((tmp_path / "kink" / "kink.json").read_text()) == before  # the same fit from run.nc
    r = subprocess.run([*cmd, "--window", "0.5"], capture_output=True, text=True, timeout=300, check=False)
    assert r.returncode == 0, r.stderr[-3000:]
    again = json.loads((tmp_path / "kink" / "kink.json").read_text())
    assert again["window_xi"] == 0.5 and before["window_xi"] == WINDOW  # the wiggle's scale, at every H
    assert {k: again["members"][0][k] for k in ("t_kick", "d_kick", "y_line")} == \
        {k: before["members"][0][k] for k in ("t_kick", "d_kick", "y_line")}
    png = tmp_path / "kinks.png"
    r = subprocess.run([sys.executable, str(ROOT / "scripts" / "studies" / "kink.py"), "--plot", str(png),
                        "--studies", str(tmp_path / "kink"), str(tmp_path / "kink_nosponge")],
                       capture_output=True, text=True, timeout=300, check=False)
    assert r.returncode == 0 and png.stat().st_size > 10_000, r.stderr[-3000:]


def test_a_resume_with_a_kick_moves_the_path_once_and_the_kicked_runs_checkpoints_resume_as_they_are(tmp_path):
    """kick.offset / kick.at (the campaign's kink studies): a resume from the checkpoint at kick.at starts with
    the tip moved sideways by the offset; the kicked run's own checkpoint resumes unkicked; a kick needs its
    checkpoint's time and a resume."""
    from torchfrac.errors import ConfigError

    base, kicked = tmp_path / "base", tmp_path / "kicked"
    torchfrac.simulate(torchfrac.compose([*TINY, "time.t_end=30", f"output.path={base / 'run.nc'}", "output.plot=false"]))
    ck = base / "checkpoint.pt"
    plain = Simulation.from_config(torchfrac.compose([*TINY, "time.t_end=40", f"resume={ck}"]))
    kick = [f"resume={ck}", "kick.offset=0.42", "kick.at=30"]
    sim = Simulation.from_config(torchfrac.compose([*TINY, "time.t_end=40", *kick, f"output.path={kicked / 'run.nc'}",
                                                    "output.plot=false"]))
    (_, y0), (_, y1) = (tip_position(s.state.phi, s.grid.dx, -0.5 * s.grid.H) for s in (plain, sim))
    assert float(y1[0] - y0[0]) == pytest.approx(0.42, abs=0.1)
    assert not torch.equal(sim.state.u, plain.state.u) and torch.equal(sim.state.dissipated, plain.state.dissipated)
    sim.run(t_end=35.0)
    again = Simulation.from_config(torchfrac.compose([*TINY, "time.t_end=40", f"resume={kicked / 'checkpoint.pt'}",
                                                      "kick.offset=0.42", "kick.at=30"]))
    assert again.t == pytest.approx(35.0) and torch.equal(again.state.phi, sim.state.phi)
    with pytest.raises(ConfigError, match="kick.at=20"):
        Simulation.from_config(torchfrac.compose([*TINY, f"resume={ck}", "kick.offset=0.42", "kick.at=20"]))
    with pytest.raises(ConfigError, match="needs resume"):
        Simulation.from_config(torchfrac.compose([*TINY, "kick.offset=0.42", "kick.at=30"]))
    with pytest.raises(ConfigError, match="needs resume"):
        Simulation.from_config(torchfrac.compose([*TINY, f"resume={ck}", "kick.offset=0.42"]))


def test_kick_response_reads_the_line_and_the_kick_from_the_whole_series():
    t = np.arange(0.0, 400.0, 0.5)
    d = 0.9 * t
    y = np.where(t <= 200.0, 1.5, 1.5 + 0.2 + 0.3 * np.exp(-(d - 180.0) / 40.0) * np.sin(2 * np.pi * d / 15.0))
    r = kick_response(t, d, y, 200.0, 20.0)
    assert r["d_kick"] == pytest.approx(180.0) and r["y_line"] == pytest.approx(1.5)
    assert r["verdict"] == "decays" and r["rate"] == pytest.approx(-1 / 40.0, rel=0.2)
    assert r["offset"] == pytest.approx(0.2, abs=0.02)
    assert kick_response(t, d, y, -1.0, 20.0)["verdict"] == "too short"


def test_a_kick_that_dies_into_the_paths_own_wiggle_decays_and_a_growing_one_still_grows():
    """The straight path has a wiggle of its own (tracker, quenched noise: 2e-3 xi here). A kick whose wiggle is
    back at that level after three windows reads as noise to the fit, but it has decayed; a wiggle that grows
    out of the same noise still grows. A last window cut short is not a window."""
    rng = np.random.default_rng(3)
    t = np.arange(0.0, 1000.0, 2.0)
    d = 0.25 * t
    noise = 2e-3 * rng.uniform(-1.0, 1.0, t.size)
    after = t > 500.0
    s = d - 125.0
    dying = 0.42 + 0.05 * np.exp(-s / 8.0) * np.sin(2 * np.pi * d / 18.0)
    y = np.where(after, dying, 0.0) + noise
    r = kick_response(t, d, y, 500.0, 26.5)
    assert r["before"] == pytest.approx(2e-3, rel=0.3)
    assert r["verdict"] == "decays" and 26.5 <= r["back_at"] <= 80.0, r
    growing = np.where(after, 0.42 + 1e-3 * np.exp(s / 30.0) * np.sin(2 * np.pi * d / 18.0), 0.0) + noise
    g = kick_response(t, d, growing, 500.0, 26.5)
    assert g["verdict"] == "grows" and g["rate"] == pytest.approx(1 / 30.0, rel=0.25), g
    dd = np.arange(0.0, 56.0, 0.5)  # two windows of 53 samples, then 6 samples of a third
    yy = np.where(dd >= 53.0, 0.3 * (dd - 53.0) ** 2, 1e-3 * np.sin(dd))
    centres, env, _ = envelopes(dd, yy, 0.0, 26.5)
    assert centres.tolist() == [13.25, 39.75] and env.max() < 2e-3


def test_a_wiggle_that_grows_again_out_of_the_paths_own_level_still_grows():
    """Back at the noise's level for most of the windows, then growing: the median of the later half is still
    at the noise, but the fit's significant growth wins (a slow instability must not read as a decay)."""
    rng = np.random.default_rng(5)
    t = np.arange(0.0, 2000.0, 2.0)
    d = 0.25 * t
    noise = 2e-3 * rng.uniform(-1.0, 1.0, t.size)
    s = d - 125.0
    late = np.where(s > 280.0, 2e-4 * np.exp((s - 280.0) / 15.0), 0.0) * np.sin(2 * np.pi * d / 18.0)
    y = np.where(t > 500.0, 0.42 + 0.05 * np.exp(-s / 8.0) * np.sin(2 * np.pi * d / 18.0) + late, 0.0) + noise
    r = kick_response(t, d, y, 500.0, 26.5)
    assert r["verdict"] == "grows" and r["rate"] > 0, r


def test_the_paths_own_wiggle_history_finds_its_early_level_and_where_it_rose():
    """A straight path's noise-level wiggle (1e-5 xi) that grows tenfold from d = 400 xi on (e-folding 40 xi):
    early 1e-5, the rise in the window past d = 400 + 40 ln 10 = 492 xi; a path that stays at its level has
    none; too short a path says nothing."""
    rng = np.random.default_rng(7)
    d = np.arange(0.0, 800.0, 0.5)
    noise = rng.uniform(-1.0, 1.0, d.size)
    grow = np.where(d > 400.0, np.exp((d - 400.0) / 40.0), 1.0)
    h = own_wiggle_history(d, 1e-5 * noise * grow)
    assert h["early"] == pytest.approx(1e-5, rel=0.2)
    assert 492.0 - WINDOW <= h["rise_d"] <= 492.0 + WINDOW, h
    assert h["peak"] == pytest.approx(h["last"]) and h["last"] > 1e-3
    flat = own_wiggle_history(d, 1e-5 * noise)
    assert math.isnan(flat["rise_d"]) and flat["peak"] < 10 * flat["early"]
    assert math.isnan(own_wiggle_history(d[:200], noise[:200])["early"])
