"""Crack-tip tracking on synthetic phi fields."""

import numpy as np
import torch

from torchfrac.diagnostics import tip_position
from torchfrac.geometry import seed_crack_phi
from torchfrac.grid import Grid


def _phi(grid, tip_x, y_c=0.0):
    x = np.arange(grid.nx) * grid.dx
    y = (np.arange(grid.ny) - (grid.ny - 1) / 2) * grid.dx - y_c
    X, Y = np.meshgrid(x, y)
    r = np.where(X <= tip_x, np.abs(Y), np.hypot(X - tip_x, Y))
    return torch.from_numpy(np.clip(r / 2.0, 0, 1))[None, None]


def test_tip_of_a_straight_seed_crack_is_subgrid_and_on_the_axis():
    g = Grid(nx=101, ny=41, dx=0.21)
    for tip in (7.0, 7.05, 7.13):
        tx, ty = tip_position(_phi(g, tip), g.dx, -(g.ny - 1) / 2 * g.dx)
        # the phi = 1/2 contour of r/2 is the circle r = 1 around the tip
        assert abs(float(tx[0]) - (tip + 1.0)) < 0.01
        assert abs(float(ty[0])) < 1e-12


def test_tip_follows_an_offset_crack():
    g = Grid(nx=101, ny=41, dx=0.21)
    tx, ty = tip_position(_phi(g, 8.0, y_c=0.5), g.dx, -(g.ny - 1) / 2 * g.dx)
    assert abs(float(tx[0]) - 9.0) < 0.02 and abs(float(ty[0]) - 0.5) < 0.05


def test_blunt_tip_with_roundoff_stays_on_the_axis():
    g = Grid(nx=101, ny=41, dx=0.21)
    phi = torch.from_numpy(seed_crack_phi(g, 10.0))[None, None].float()
    phi = phi * (1 + 1e-6 * torch.rand_like(phi))
    _, ty = tip_position(phi, g.dx, -(g.ny - 1) / 2 * g.dx)
    assert abs(float(ty[0])) < 0.5 * g.dx


def test_no_crack_gives_nan():
    g = Grid(nx=11, ny=11, dx=0.21)
    tx, ty = tip_position(torch.ones(2, 1, 11, 11, dtype=torch.float64), g.dx, 0.0)
    assert torch.isnan(tx).all() and torch.isnan(ty).all()
