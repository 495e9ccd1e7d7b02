"""The Python API: simulate(), Simulation step control, divergence of one member."""

import numpy as np
import torch
import xarray as xr

import torchfrac
from torchfrac.simulation import DIVERGED, RUNNING, Simulation

SMALL = {"geometry": {"H": 6.3, "W": 12.6, "end_margin": 1.0}, "time": {"t_end": 3.0},
         "output": {"interval": 0.5, "progress": False}, "dtype": "float64"}


def test_simulate_plain_dict_without_hydra_writes_file(tmp_path):
    ds = torchfrac.simulate(SMALL, path=tmp_path / "a.nc")
    assert (tmp_path / "a.nc").exists() and (tmp_path / "a.png").exists()
    back = xr.open_dataset(tmp_path / "a.nc")
    assert np.allclose(back.tip_x.values, ds.tip_x.values, equal_nan=True)
    assert back.sizes["time"] == 7


def test_step_level_control():
    sim = Simulation.from_config(SMALL)
    e0 = sim.energies()
    sim.advance(50)
    assert sim.step == 50 and abs(sim.t - 50 * sim.dt) < 1e-12
    e1 = sim.energies()
    assert set(e0) >= {"kinetic_energy", "potential_energy", "dissipated_energy", "total_energy"}
    assert abs(e1["total_energy"][0] - e0["total_energy"][0]) < 1e-2 * (1 + e1["dissipated_energy"][0])
    tx, ty = sim.tip()
    assert np.isfinite(ty).all()
    assert tx.shape == (1,) and np.isfinite(tx).all()


def test_one_diverged_member_does_not_disturb_the_others():
    released = {"init": {"start": "released"}}  # any deterministic start will do; this one needs no relaxation
    cfg = {**SMALL, **released, "load": {"G0_over_Gamma0": [2.0, 2.6]}}
    batch = Simulation.from_config(cfg)
    u = batch.state.u.clone()
    u[1, 1, 10, 10] = float("nan")
    batch.state = batch.state.replace(u=u)
    ds = batch.run()
    solo = Simulation.from_config({**SMALL, **released, "load": {"G0_over_Gamma0": 2.0}}).run()
    assert int(ds.final_status.values[1]) == DIVERGED
    assert ds.diverged_time.values[1] == 0.0 or np.isfinite(ds.diverged_time.values[1])
    assert int(ds.final_status.values[0]) in (RUNNING, 1, 2)
    assert np.allclose(ds.tip_x.values[0], solo.tip_x.values[0], rtol=0, atol=1e-12)
    assert np.isnan(ds.tip_x.values[1, 1:]).all()
    assert torch.isfinite(batch.state.u[0]).all()


def test_noise_is_seeded_and_breaks_the_mirror_symmetry():
    base = {**SMALL, "noise": {"amplitude": 1e-3, "seed": [3, 3, 4]}}
    sim = Simulation.from_config(base)
    phi = sim.state.phi
    assert torch.equal(phi[0], phi[1]) and not torch.equal(phi[0], phi[2])
    assert (phi[0] - phi[0].flip(-2)).abs().max() > 1e-5
    clean = Simulation.from_config(SMALL).state.phi[0]
    assert torch.equal(clean, clean.flip(-2))  # the preload's relaxation keeps the mirror symmetry exactly
    released = {"init": {"start": "released"}}
    seeded = Simulation.from_config({**base, **released}).state.phi[0]
    assert float((Simulation.from_config({**SMALL, **released}).state.phi[0] - seeded).abs().max()) <= 1e-3


def test_snapshots_at_requested_times_and_at_the_end():
    ds = Simulation.from_config({**SMALL, "output": {**SMALL["output"], "snapshot_times": [1.0, 2.0]}}).run()
    assert list(np.round(ds.snapshot_time.values, 6)) == [1.0, 2.0, 3.0]
    assert ds.phi.dims == ("snapshot_time", "member", "y", "x")
    assert float(ds.strain_energy.max()) > 0 and ds.strain_energy.attrs["units_scale"] == "mu"


def test_a_run_in_segments_is_the_same_run():
    """run(t_end=...) then run(): the same samples, snapshots and final state as one run() (a segment ends on the
    sample grid, takes no extra snapshot and says it is a segment)."""
    cfg = {**SMALL, "init": {"start": "released"}, "output": {**SMALL["output"], "snapshot_interval": 1.0}}
    whole = Simulation.from_config(cfg)
    one = whole.run()
    parts = Simulation.from_config(cfg)
    first = parts.run(t_end=1.25)
    assert parts.run_status == "segment to t = 1.5 tau" and abs(parts.t - 1.5) < 1e-9  # the next sample
    assert first.sizes["time"] == 4 and first.sizes["snapshot_time"] == 1
    two = parts.run()
    assert parts.run_status == "completed"
    assert np.array_equal(one.time.values, two.time.values)
    assert np.array_equal(one.snapshot_time.values, two.snapshot_time.values)
    for k in ("tip_x", "total_energy", "G_steady"):
        assert np.array_equal(one[k].values, two[k].values, equal_nan=True), k
    assert torch.equal(whole.state.u, parts.state.u) and torch.equal(whole.state.phi, parts.state.phi)


def test_a_finite_blow_up_is_caught_by_the_energy_identity(caplog):
    """Energy put into member 1 after the first sample (a node displaced by 0.3 or 3 xi: finite fields, so the finiteness
    check does not see it) breaks the energy identity: `energy_error` shows it, a warning says so once above
    diagnostics.energy_warn, and above energy_diverged the member is diverged and frozen; member 0 runs on
    as alone, its energy_error within 1e-4."""
    released = {"init": {"start": "released"}}
    cfg = {**SMALL, **released, "load": {"G0_over_Gamma0": [2.0, 2.0]}}
    quiet = Simulation.from_config({**cfg, "diagnostics": {"energy_diverged": 1e6}})
    quiet.run(t_end=0.5)
    u = quiet.state.u.clone()
    u[1, 1, 10, 20] += 0.3
    quiet.state = quiet.state.replace(u=u)
    with caplog.at_level("WARNING", logger="torchfrac"):
        ds = quiet.run()
    err = ds.energy_error.values
    assert ds.energy_error.attrs["units"] == "1" and np.abs(err[0]).max() < 1e-4
    assert err[1, -1] > 1e-2 and int(ds.final_status.values[1]) != DIVERGED
    assert sum("member 1: the energy identity is off" in r.message for r in caplog.records) == 1
    batch = Simulation.from_config(cfg)
    batch.run(t_end=0.5)
    u = batch.state.u.clone()
    u[1, 1, 10, 20] += 3.0
    batch.state = batch.state.replace(u=u)
    ds = batch.run()
    solo = Simulation.from_config({**SMALL, **released, "load": {"G0_over_Gamma0": 2.0}}).run()
    assert int(ds.final_status.values[1]) == DIVERGED and abs(float(ds.diverged_time.values[1]) - 1.0) < 1e-9
    assert np.isnan(ds.tip_x.values[1, 2:]).all() and torch.count_nonzero(batch.state.u[1]) == 0
    assert np.allclose(ds.tip_x.values[0], solo.tip_x.values[0], rtol=0, atol=1e-12)
