"""Void nodes (every cell around them broken): their momentum is zeroed after each step, its energy dissipated.

Every step backend's quench on this case (the compiled and fused ones included) is checked by
tests/test_backends.py."""

import dataclasses

import pytest
import torch
from helpers import strip

from torchfrac.kernels.fast import staged_step
from torchfrac.model import cell_weights, kinetic_energy, nodal_mass, void_mask
from torchfrac.state import STATE_FIELDS
from torchfrac.stepper import init_fn, step_fn


def _with_void(mass="degraded"):
    m, s, _ = strip(H=4.2, W=8.4, G=[2.6, 3.2], relax_u=False, mass=mass)
    phi = s.phi.clone()
    phi[..., 8:13, 5:15] = 0.0  # a broken block: the nodes inside it have only broken cells around them
    gen = torch.Generator().manual_seed(3)
    p = 1e-4 * torch.randn(s.p.shape, generator=gen, dtype=s.p.dtype) * m.free
    return m, init_fn(m, s.u, p, phi)


def test_void_mask_is_the_inside_of_the_broken_block():
    m, s = _with_void()
    void = void_mask(m, nodal_mass(m, cell_weights(m, s.phi)[1]))[:, 0]
    expect = torch.zeros_like(void)
    expect[:, 9:12, 6:14] = True  # nodes whose four cells are all inside the block
    assert torch.equal(void, expect)


def test_quench_zeroes_void_momentum_and_dissipates_its_kinetic_energy():
    m, s = _with_void()
    off = dataclasses.replace(m, void_quench=False)
    a, b = step_fn(m, s, 0.005), step_fn(off, s, 0.005)
    void = void_mask(m, nodal_mass(m, cell_weights(m, a.phi)[1])).expand_as(a.p)
    assert void.any()
    assert torch.equal(a.p[void], torch.zeros_like(a.p[void]))
    assert (b.p[void] != 0).any()
    assert torch.equal(a.p[~void], b.p[~void]) and torch.equal(a.u, b.u) and torch.equal(a.phi, b.phi)
    removed = kinetic_energy(m, b.p, b.phi) - kinetic_energy(m, a.p, a.phi)
    assert (removed > 0).all()
    torch.testing.assert_close(a.dissipated - b.dissipated, removed, rtol=1e-10, atol=0)


def test_no_quench_with_constant_mass():
    """With f = 1 no node is void: the switch changes nothing."""
    m, s = _with_void(mass="constant")
    assert not m.quenches
    a, b = step_fn(m, s, 0.005), step_fn(dataclasses.replace(m, void_quench=False), s, 0.005)
    assert torch.equal(a.p, b.p) and torch.equal(a.dissipated, b.dissipated)


@pytest.mark.parametrize("quench", [True, False])
def test_staged_step_quenches_like_step_fn(quench):
    m, s = _with_void()
    m = dataclasses.replace(m, void_quench=quench)
    a, b = s, s
    for _ in range(5):
        a, b = step_fn(m, a, 0.005), staged_step(m, b, 0.005)
    for k in STATE_FIELDS:
        x, y = getattr(b, k), getattr(a, k)
        assert float((x - y).abs().max()) <= 1e-12 * float(y.abs().max().clamp_min(1e-300)), k
