"""torchfrac.build: the run's parts from a resolved config (build) and the state at t = 0 (start), which
Simulation takes as they are."""

import dataclasses

import numpy as np
import pytest
import torch

from torchfrac.build import Built, build, estimate_sizes, start
from torchfrac.config import ConfigError, resolve
from torchfrac.simulation import STATE_FIELDS, Simulation

TINY = {"geometry": {"H": 4.41, "W": 8.4, "end_margin": 1.0}, "time": {"t_end": 2.0},
        "init": {"start": "released"}, "output": {"interval": 0.5, "progress": False},
        "load": {"G0_over_Gamma0": [1.5, 2.5]}}


def test_build_makes_the_parts_the_simulation_takes():
    b = build(resolve(TINY))
    assert isinstance(b, Built) and b.grid.H == pytest.approx(4.41) and b.eps.shape == (2,)
    assert b.eps[1] > b.eps[0] > 0 and b.dt == 0.005 and b.dt < min(b.limits.values())
    assert b.J_half_length == pytest.approx(0.2 * b.grid.H) and b.model.grid is b.grid
    assert b.sizes == estimate_sizes(b)
    sim = Simulation.from_config(TINY)
    for f in dataclasses.fields(Built):
        a, c = getattr(sim, f.name), getattr(b, f.name)
        assert type(a) is type(c), f.name
        if isinstance(c, np.ndarray):
            assert np.array_equal(a, c), f.name
    s = start(b).state
    for k in STATE_FIELDS:
        assert torch.equal(getattr(s, k), getattr(sim.state, k)), k


def test_build_refuses_before_any_work():
    with pytest.raises(ConfigError, match="output.path"):
        build(resolve({**TINY, "output": {**TINY["output"], "path": "/tmp/not-a-file.txt"}}))
    with pytest.raises(ConfigError, match="output.max_bytes"):
        build(resolve({**TINY, "output": {**TINY["output"], "max_bytes": 10.0}}))


@pytest.mark.parametrize("ramp_time", [0.0, 5.0])
def test_the_preload_start_hands_the_ramp_its_strains(ramp_time):
    b = build(resolve({**TINY, "init": {"start": "preload", "ramp_time": ramp_time}}))
    st = start(b)
    assert (st.eps_start < b.eps).all() and list(st.relax_info["preload"]) == [0.9, 0.9]
    assert np.array_equal(st.eps_applied, b.eps if ramp_time <= 0 else st.eps_start)
    sim = Simulation.from_config({**TINY, "init": {"start": "preload", "ramp_time": ramp_time}})
    assert np.array_equal(sim.eps_start, st.eps_start) and np.array_equal(sim.eps_applied, st.eps_applied)
    assert sim.ramping() == (ramp_time > 0)
    released = start(build(resolve(TINY)))
    assert np.array_equal(released.eps_start, b.eps) and np.array_equal(released.eps_applied, b.eps)


def test_a_dt_above_a_limit_is_refused_naming_what_sets_the_limit():
    """A fast material (material.beta = 1.12 c_s in xi/tau) puts the compressed limit below the default dt: the
    refusal names time.dt and the keys the limit follows from (tests/test_validation.py's random configs found a
    message naming none of the keys they set)."""
    with pytest.raises(ConfigError, match=r"time\.dt=0\.005 .*compressed.*material\.beta=1\.12"):
        build(resolve({**TINY, "material": {"beta": 1.12}}))
