"""The centred crack (geometry=centered, the paper's Fig. S3): two tips, crack length, status."""

import numpy as np
import pytest

import torchfrac
from torchfrac.config import ConfigError
from torchfrac.simulation import REACHED_END, Simulation

QUIET = ["output.progress=false", "output.checkpoint_interval=null"]
SMALL = [*QUIET, "geometry=centered", "geometry.H=10.29", "geometry.W=30.03", "geometry.seed_length=6",
         "geometry.end_margin=3"]


@pytest.mark.heavy
def test_centred_crack_grows_at_both_tips_symmetrically_until_one_reaches_an_end():
    ds = Simulation.from_config(torchfrac.compose([*SMALL, "load.G0_over_Gamma0=[1.5,2.5]", "time.t_end=80",
                                                   "dtype=float64"])).run()
    W = 30.03
    right, left = ds.tip_x.values, ds.left_tip_x.values
    assert np.allclose(right[:, 0] + left[:, 0], W, atol=1e-9)  # the seed is centred
    assert np.allclose(right + left, W, atol=1e-6)  # no noise: the crack stays symmetric in x
    assert np.allclose(ds.crack_length.values, right - left)
    assert np.allclose(ds.v.values, ds.left_v.values, atol=1e-6)
    a = ds.crack_length.values
    assert (a[:, -1] > a[:, 0] + 5).all() and (np.diff(a, axis=1) > -1e-9).all()  # it only grows
    assert (ds.final_status.values == REACHED_END).all()
    assert (right[:, -1] >= W - 3 - 0.5).all() and ds.left_tip_y.attrs["units_scale"] == "xi"
    assert ds.attrs["geometry"] == "centered"


def test_centred_seed_must_leave_room_at_both_ends():
    with pytest.raises(ConfigError, match="geometry.seed_length"):
        Simulation.from_config(torchfrac.compose([*SMALL, "geometry.seed_length=26"]))
