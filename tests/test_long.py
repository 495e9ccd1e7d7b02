"""Whole-run stability (slow): a crack driven through an H = 40 xi strip to its end."""

import numpy as np
import pytest
import torch

import torchfrac
from torchfrac.simulation import REACHED_END, Simulation


@pytest.mark.slow
def test_crack_runs_to_the_end_of_an_H40_strip_in_float32():
    cfg = torchfrac.compose(["geometry.H=40.11", "geometry.W=60.06", "geometry.crack_tip=0.5",
                             "load.G0_over_Gamma0=2.6", "material.ell0_over_xi=0.29", "dtype=float32",
                             "time.t_end=400", "output.progress=false"])
    sim = Simulation.from_config(cfg)
    ds = sim.run()
    assert int(ds.final_status.values[0]) == REACHED_END
    assert np.isfinite(ds.total_energy.values).all()
    assert torch.isfinite(sim.state.u).all() and torch.isfinite(sim.state.p).all()
    # no damage nucleated away from the crack line
    _, y = sim.grid.coords()
    far = (y.abs() > 3.0).view(-1, 1) & (sim.state.phi[0, 0].double() < 0.5)
    assert int(far.sum()) == 0
    # the crack stayed straight and got fast
    assert np.nanmax(np.abs(ds.tip_y.values)) < 0.5
    assert np.nanmax(ds.v.values[0, 10:]) > 0.85
