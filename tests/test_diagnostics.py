"""Crack-tip tracking on synthetic phi fields."""

import itertools

import numpy as np
import torch

from torchfrac.diagnostics import tip_position
from torchfrac.diagnostics.branches import branch_count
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


def _segments_phi(grid, segments, y_shift=0.0):
    """phi = clip(r / 2, 0, 1) with r the distance to the nearest of the segments ((x0, y0), (x1, y1)) (xi)."""
    x = np.arange(grid.nx) * grid.dx
    y = (np.arange(grid.ny) - (grid.ny - 1) / 2) * grid.dx - y_shift
    X, Y = np.meshgrid(x, y)
    r = np.full(X.shape, np.inf)
    for (x0, y0), (x1, y1) in segments:
        dxs, dys = x1 - x0, y1 - y0
        s = np.clip(((X - x0) * dxs + (Y - y0) * dys) / (dxs * dxs + dys * dys), 0.0, 1.0)
        r = np.minimum(r, np.hypot(X - x0 - s * dxs, Y - y0 - s * dys))
    return torch.from_numpy(np.clip(r / 2.0, 0, 1))[None, None]


def _fork(x_fork, upper_tip, lower_tip, slope=0.5):
    return [((0.0, 0.0), (x_fork, 0.0)), ((x_fork, 0.0), (upper_tip, slope * (upper_tip - x_fork))),
            ((x_fork, 0.0), (lower_tip, -slope * (lower_tip - x_fork)))]


def test_branch_count_tells_one_crack_from_a_forked_one_and_finds_the_fork():
    g = Grid(nx=301, ny=121, dx=0.21)
    y0 = -(g.ny - 1) / 2 * g.dx
    xs = np.linspace(0.0, 50.0, 400)
    wavy = [((a, 3.0 * np.sin(2 * np.pi * a / 30.0)), (b, 3.0 * np.sin(2 * np.pi * b / 30.0)))
            for a, b in itertools.pairwise(xs)]  # A = 3, lambda = 30 xi: slope up to 0.63
    phi = torch.cat([_segments_phi(g, [((0.0, 0.0), (40.0, 0.0))]),
                     _segments_phi(g, wavy),
                     _segments_phi(g, _fork(35.0, 50.0, 48.0)),
                     _segments_phi(g, _fork(35.0, 50.0, 48.0), y_shift=2.0),
                     torch.ones(1, 1, g.ny, g.nx, dtype=torch.float64)])
    tx, _ = tip_position(phi, g.dx, y0)
    n, fork_y = branch_count(phi, g.dx, y0, tx, near=2.0, far=8.0)
    assert n[:4].tolist() == [1.0, 1.0, 2.0, 2.0] and torch.isnan(n[4])
    assert torch.isnan(fork_y[:2]).all() and torch.isnan(fork_y[4])
    # 8 xi behind the lead, branches at y = +-(x - 35) / 2: the gap's middle is on the axis, moved up with the crack
    assert abs(float(fork_y[2])) < 0.25 and abs(float(fork_y[3]) - float(fork_y[2]) - 2.0) < 0.25


def test_a_band_keeps_the_tracker_on_one_branch():
    g = Grid(nx=301, ny=121, dx=0.21)
    y0 = -(g.ny - 1) / 2 * g.dx
    # the lower branch leads by 0.5 xi: the free tracker's y mixes both branches (the jumps of an unnoticed
    # split); restricted to y > 0 it follows the upper branch, to y < 0 the lower one
    phi = torch.cat([_segments_phi(g, _fork(35.0, 47.5, 48.0))] * 2)
    free_x, free_y = tip_position(phi[:1], g.dx, y0)
    assert -6.0 < float(free_y[0]) < -2.0
    band = (torch.tensor([0.0, -np.inf], dtype=torch.float64), torch.tensor([np.inf, 0.0], dtype=torch.float64))
    tx, ty = tip_position(phi, g.dx, y0, band=band)
    # the phi = 1/2 contour is the circle r = 1 around each branch's end: its rightmost point is 1 xi beyond it
    assert abs(float(tx[0]) - 48.5) < 0.02 and abs(float(ty[0]) - 0.5 * 12.5) < 0.6
    assert abs(float(tx[1]) - 49.0) < 0.02 and abs(float(ty[1]) + 0.5 * 13.0) < 0.6
    assert abs(float(free_x[0]) - 49.0) < 0.02
