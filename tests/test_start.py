"""The clean start (init.start=preload): a crack below threshold stays put, the first samples are physical,
the energy identity holds from t = 0 with the ramp's work counted."""

import numpy as np
import pytest

import torchfrac
from torchfrac.simulation import Simulation

QUIET = ["output.progress=false", "output.checkpoint_interval=null"]
STRIP = ["geometry.H=12.39", "geometry.W=24.99", "geometry.crack_tip=0.4", "geometry.end_margin=4"]


def _run(*over: str):
    return Simulation.from_config(torchfrac.compose([*QUIET, *over])).run()


def test_a_crack_below_the_threshold_does_not_move():
    """G0/Gamma0 = 0.8 in float32 (the run's default dtype): the preload is a static equilibrium of u and phi."""
    ds = _run(*STRIP, "load.G0_over_Gamma0=[0.5,0.8]", "time.t_end=60", "time.arrest_time=20")
    x = ds.tip_x.values
    assert np.abs(x - x[:, :1]).max() < 0.05, np.abs(x - x[:, :1]).max(axis=1)
    assert (ds.final_status.values == 1).all()  # arrested
    assert float(np.abs(ds.kinetic_energy.values).max()) < 1e-6


@pytest.mark.heavy
def test_the_default_run_has_no_supersonic_sample():
    """The README's main job: the crack accelerates from rest; no sample reports v above c_s."""
    ds = _run()
    v = ds.v.values[0]
    assert np.isfinite(v).all() and v.max() < 1.0, v.max()
    assert v[0] < 0.2 and v.max() > 0.85  # from rest to near the shear wave speed
    assert int(ds.final_status.values[0]) == 2


def test_energy_identity_holds_from_t0_with_the_ramp_work():
    """float64, G0/Gamma0 = 3: T + U + D - ramp_work is conserved through the ramp (the relaxed start, whose seed
    tip collapses in 0.3 tau, loses 1e-2 of U in the first 2 tau)."""
    ds = _run(*STRIP, "load.G0_over_Gamma0=3.0", "time.t_end=12", "output.interval=0.5", "dtype=float64")
    bal = (ds.total_energy - ds.ramp_work - ds.treadmill_energy).values[0]
    U0 = float(ds.elastic_energy.values[0, 0])
    assert np.abs(bal - bal[0]).max() < 1e-5 * U0, np.abs(bal - bal[0]).max() / U0
    assert float(ds.ramp_work.values[0, -1]) > 0.5 * U0  # the ramp did bring in the load
    assert np.allclose(ds.applied_eps_yy.values[0, -1], ds.eps_yy.values[0])
    assert float(ds.v.values[0, 0]) < 0.1 and float(ds.tip_x.values[0, -1] - ds.tip_x.values[0, 0]) > 1.0
