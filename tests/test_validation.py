"""Property-based: random and malformed configs either run or fail with a ConfigError that names a key they set.

Any other exception (a ValueError from the numerics included) fails these tests: it is a bug, not a refusal.
"""

from __future__ import annotations

import math

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from omegaconf import OmegaConf

from torchfrac.checkpoint import flatten
from torchfrac.config import Config, ConfigError, resolve
from torchfrac.simulation import Simulation

DEFAULTS = flatten(OmegaConf.to_container(OmegaConf.structured(Config)))
CHOICES = {"material.elasticity": ["neo_hookean", "linear"], "material.mass": ["degraded", "constant"],
           "grid.stencil": ["conv", "shift"], "device": ["auto", "cpu"], "dtype": ["float32", "float64"]}

junk = st.one_of(
    st.none(), st.booleans(), st.integers(-10**7, 10**7), st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=6), st.lists(st.one_of(st.floats(-5, 5), st.integers(-3, 3), st.text(max_size=2)), max_size=3),
    st.dictionaries(st.text(min_size=1, max_size=3), st.integers(), max_size=2),
)


def near(key: str):
    """Values a user might plausibly type for ``key``: scaled defaults, allowed words, small lists."""
    d = DEFAULTS.get(key)
    if key in CHOICES:
        return st.sampled_from([*CHOICES[key], "Linear", ""])
    if isinstance(d, bool):
        return st.booleans()
    if isinstance(d, (int, float)) and d:
        scaled = st.floats(-2.0, 12.0).map(lambda f, d=d: round(d * f, 3))
        return st.one_of(scaled, st.lists(scaled, min_size=1, max_size=2))
    return st.one_of(st.floats(-1.0, 5.0), st.lists(st.floats(0.0, 3.0), max_size=2))


def nest(flat: dict[str, object]) -> dict:
    out: dict = {}
    for key, value in flat.items():
        node = out
        *head, last = key.split(".")
        for part in head:
            if not isinstance(node.get(part), dict):
                node[part] = {}
            node = node[part]
        node[last] = value
    return out


KEYS = sorted(DEFAULTS)


def given_keys(cfg: dict, prefix: str = "") -> set[str]:
    """Every dotted key path set in ``cfg`` and its parents (``{"a": {"b": 1}}`` gives ``a`` and ``a.b``)."""
    out: set[str] = set()
    for k, v in cfg.items():
        path = f"{prefix}{k}"
        out.add(path)
        if isinstance(v, dict):
            out |= given_keys(v, path + ".")
    return out


def assert_names_a_given_key(err: ConfigError, cfg: dict) -> None:
    """The refusal names (``key=``, ``key[i]`` or the key's repr) one of the keys the config set."""
    msg = str(err)
    keys = given_keys(cfg)
    assert any(f"{k}=" in msg or repr(k) in msg or f"{k}[" in msg for k in keys), (msg, sorted(keys))
key_st = st.one_of(st.sampled_from(KEYS), st.sampled_from(["material.youngs_modulus", "bogus", "time.dt.sub", "grid"]))


@st.composite
def configs(draw, keys=key_st, max_size: int = 6):
    flat = {}
    for key in draw(st.lists(keys, max_size=max_size, unique=True)):
        flat[key] = draw(st.one_of(junk, near(key)) if draw(st.booleans()) else near(key))
    return nest(flat)


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(configs())
def test_validation_accepts_or_names_the_problem(cfg):
    try:
        r = resolve(cfg)
    except ConfigError as e:
        assert_names_a_given_key(e, cfg)
        return
    assert len(r.members) >= 1
    for m in r.members:
        assert all(math.isfinite(v) and v > 0 for v in (m.G0_over_Gamma0, m.ell0_over_xi, m.beta))


TINY = {"geometry": {"H": 4.41, "W": 8.4, "end_margin": 1.0}, "time": {"t_end": 0.1},
        "output": {"interval": 0.05, "progress": False, "checkpoint_interval": None}}
RUN_KEYS = [k for k in KEYS if k.split(".")[0] in ("material", "load", "noise", "init", "time", "grid")
            or k in ("dtype", "device", "geometry.crack_tip", "geometry.end_margin")]


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(configs(keys=st.sampled_from(RUN_KEYS), max_size=3))
def test_random_configs_run_or_fail_cleanly(cfg):
    merged = OmegaConf.merge(OmegaConf.create(TINY), OmegaConf.create(cfg)) if cfg else OmegaConf.create(TINY)
    t_end = OmegaConf.select(merged, "time.t_end")
    if isinstance(t_end, (int, float)) and not isinstance(t_end, bool) and t_end > 0.1:
        merged.time.t_end = 0.1  # keep the run short; validation of t_end is covered above
    try:
        sim = Simulation.from_config(merged)
    except ConfigError as e:
        assert_names_a_given_key(e, {**TINY, **cfg} if cfg else TINY)
        return
    if sim.grid.n_cells > 50_000 or math.ceil(sim.cfg.time.t_end / sim.dt) > 2000:
        return  # valid, but too big for a unit test
    ds = sim.run()
    assert ds.sizes["member"] == len(sim.members)
