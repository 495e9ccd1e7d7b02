"""Config composition, validation and batch expansion (no solver work)."""

import pytest

import torchfrac
from torchfrac.config import ConfigError, resolve, to_config
from torchfrac.simulation import Simulation

TINY = ["geometry.H=4.2", "geometry.W=8.4", "geometry.end_margin=1", "time.t_end=1", "output.progress=false"]


def test_compose_defaults():
    cfg = torchfrac.compose()
    assert cfg.material.elasticity == "neo_hookean" and cfg.material.mass == "degraded"
    assert cfg.grid.dx == 0.21 and cfg.dtype == "float32"


def test_list_values_make_a_cartesian_batch():
    cfg = torchfrac.compose(["load.G0_over_Gamma0=[2,2.6,3]", "noise.seed=[1,2]"])
    r = resolve(cfg)
    assert len(r.members) == 6
    assert {m.G0_over_Gamma0 for m in r.members} == {2.0, 2.6, 3.0}
    assert {m.seed for m in r.members} == {1, 2}


@pytest.mark.parametrize("override, key, value", [
    ("material=linear", "material.elasticity", "linear"),
    ("material=constant_mass", "material.mass", "constant"),
    ("noise=quenched", "noise.amplitude", 1.0e-3),
    ("init=released", "init.start", "released"),
    ("init=relaxed", "init.start", "relaxed"),
    ("geometry=treadmill", "geometry.kind", "treadmill"),
    ("geometry=centered", "geometry.kind", "centered"),
])
def test_config_groups_set_what_they_name(override, key, value):
    """Each group option composes, validates, and sets its key (and only the default differs without it)."""
    from omegaconf import OmegaConf

    cfg = torchfrac.compose([override])
    assert OmegaConf.select(cfg, key) == value
    assert OmegaConf.select(torchfrac.compose(), key) != value
    assert len(resolve(cfg).members) == 1


@pytest.mark.parametrize(
    "override, key",
    [
        ("geometry.H=0", "geometry.H"),
        ("geometry.H=-4.2", "geometry.H"),
        ("geometry.W=0", "geometry.W"),
        ("grid.dx=0", "grid.dx"),
        ("time.dt=0", "time.dt"),
        ("time.dt=-0.01", "time.dt"),
        ("time.t_end=0", "time.t_end"),
        ("material.ell0_over_xi=0", "material.ell0_over_xi"),
        ("material.ell0_over_xi=[0.29,-1]", "material.ell0_over_xi"),
        ("material.beta=-0.28", "material.beta"),
        ("load.G0_over_Gamma0=0", "load.G0_over_Gamma0"),
        ("material.elasticity=rubber", "material.elasticity"),
        ("material.mass=heavy", "material.mass"),
        ("geometry.H=4.3", "geometry.H"),
        ("geometry.W=8.5", "geometry.W"),
        ("geometry.H=2.1", "geometry.H"),
        ("time.dt=0.02", "time.dt"),
        ("noise.seed=-1", "noise.seed"),
        ("dtype=float16", "dtype"),
        ("grid.stencil=fft", "grid.stencil"),
        ("material.J_guard=0.3", "material.J_guard"),
        ("material.residual=-1", "material.residual"),
        ("geometry.end_margin=10", "geometry.end_margin"),
        ("output.path=/tmp/torchfrac-test-dir-not-a-file", "output.path"),
        ("output.path=/proc/torchfrac/run.nc", "output.path"),
        ("output.checkpoint_interval=-1", "output.checkpoint_interval"),
        ("output.snapshot_times=[1,nan]", "output.snapshot_times[1]"),
        ("init.relax_tol=0", "init.relax_tol"),
        ("init.seed_max_cycles=-1", "init.seed_max_cycles"),
        ("resume=/nonexistent/checkpoint.pt", "resume"),
    ],
)
def test_bad_input_names_the_key(override, key):
    cfg = torchfrac.compose([*TINY, override])
    with pytest.raises(ConfigError) as err:
        Simulation.from_config(cfg)
    assert f"{key}=" in str(err.value) or f"key {key!r}" in str(err.value), str(err.value)


def test_dt_above_stability_limit_says_so():
    with pytest.raises(ConfigError, match="stability limit"):
        Simulation.from_config(torchfrac.compose([*TINY, "time.dt=0.02"]))


def test_wake_limit_warns_where_the_measured_blow_up_was(caplog):
    """Squeezed cells stretched across (a fast crack's wake) have a lower limit than the uniaxial check's: with
    J_min = 0.1 it lies between the dt that blew up (0.005) and the one that ran on (0.0025); the default J_min
    keeps the default dt below it. Advisory: a warning, not a refusal."""
    from torchfrac.stability import compressed_dt_limit, wake_dt_limit

    for j_min in (0.2, 0.1):
        wake = wake_dt_limit(0.21, [0.28], "neo_hookean", "degraded", j_min, 0.1)
        assert wake < 0.6 * compressed_dt_limit(0.21, 0.28, "neo_hookean", "degraded", j_min, 0.1)
    assert 0.0025 < wake_dt_limit(0.21, [0.28], "neo_hookean", "degraded", 0.1, 0.1) < 0.005
    assert wake_dt_limit(0.21, [0.28], "neo_hookean", "degraded", 0.2, 0.1) > 0.005
    with caplog.at_level("WARNING", logger="torchfrac"):
        Simulation.from_config(torchfrac.compose(TINY))
        assert "wake limit" not in caplog.text
        sim = Simulation.from_config(torchfrac.compose([*TINY, "material.J_min=0.1"]))
        assert "wake limit" in caplog.text and sim.wake_limit < sim.dt
        caplog.clear()
        Simulation.from_config(torchfrac.compose([*TINY, "material.J_min=0.1", "time.dt=0.0025"]))
        assert "wake limit" not in caplog.text


def test_non_whole_cells_suggests_valid_lengths():
    with pytest.raises(ConfigError, match="not a whole number of cells.*4.2"):
        Simulation.from_config(torchfrac.compose([*TINY, "geometry.H=4.3"]))


def test_unknown_key_fails_at_once():
    from hydra.errors import ConfigCompositionException

    with pytest.raises(ConfigCompositionException):
        torchfrac.compose(["material.youngs_modulus=3"])
    with pytest.raises(ConfigError, match="material.youngs_modulus"):
        to_config({"material": {"youngs_modulus": 3}})


def test_wrong_type_fails_at_once():
    with pytest.raises(ConfigError, match="geometry.H.*tall"):
        to_config({"geometry": {"H": "tall"}})
