"""Breaking-rate limit (time.phi_keep = theta): a step lowers phi to no less than theta phi."""

import dataclasses

import pytest
import torch
from helpers import strip

from torchfrac.kernels.fast import staged_step
from torchfrac.state import STATE_FIELDS
from torchfrac.stepper import step_fn

DT = 0.01


def _hard():
    """A relaxed seed crack in a 75 % stretch (ell0/xi = 2.9, G0/Gamma0 = 6 in a 4.2 xi strip), stepped with the
    plain scheme (theta = 0) until one explicit phi step would take some node below half its phi."""
    m, s, _ = strip(H=4.2, W=8.4, G=[6.0], ell0=2.9)
    off = dataclasses.replace(m, phi_keep=0.0)
    for _ in range(400):
        nxt = step_fn(off, s, DT)
        if (nxt.phi < 0.5 * s.phi).any():
            return m, s
        s = nxt
    raise AssertionError("the plain step never overshot in 400 steps")


def test_limit_binds_where_an_explicit_step_would_overshoot():
    m, s = _hard()
    off = dataclasses.replace(m, phi_keep=0.0)
    a, b = step_fn(m, s, DT), step_fn(off, s, DT)
    assert (a.phi >= 0.5 * s.phi).all()
    bound = b.phi < 0.5 * s.phi
    assert bound.any()
    assert torch.equal(a.phi[bound], 0.5 * s.phi[bound])


def test_limit_changes_nothing_where_it_does_not_bind():
    """In a mildly loaded strip (default parameters) no node loses half its phi in a step: bitwise the plain step."""
    m, s, _ = strip(H=4.2, W=8.4, G=[2.6], relax_u=False)
    s = s.replace(phi=s.phi.clamp(min=0.2))
    off = dataclasses.replace(m, phi_keep=0.0)
    a, b = step_fn(m, s, 0.005), step_fn(off, s, 0.005)
    assert (b.phi >= 0.5 * s.phi).all()
    for k in STATE_FIELDS:
        assert torch.equal(getattr(a, k), getattr(b, k)), k


@pytest.mark.parametrize("keep", [0.5, 0.0])
def test_staged_step_limits_like_step_fn(keep):
    m, s = _hard()
    m = dataclasses.replace(m, phi_keep=keep)
    a, b = s, s
    for _ in range(5):
        a, b = step_fn(m, a, DT), staged_step(m, b, DT)
    for k in STATE_FIELDS:
        x, y = getattr(b, k), getattr(a, k)
        assert float((x - y).abs().max()) <= 1e-12 * float(y.abs().max().clamp_min(1e-300)), k
