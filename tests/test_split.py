"""Tip-splitting bookkeeping of the recorder: confirmation, the branch followed, status, checkpoints."""

import numpy as np
import torch

from torchfrac.recording import ARRESTED, REACHED_END, RUNNING, TIP_SPLIT, Recorder


def _sample(rec, t, branches, lead_y, fork_y=0.3, at_end=(False, False)):
    x = np.array([t, t])  # both tips keep moving: 1 xi per tau
    values = {"tip_x": x, "tip_y": np.zeros(2), "lead_x": x, "lead_y": np.asarray(lead_y, float),
              "branches": np.asarray(branches, float), "fork_y": np.array([fork_y, np.nan])}
    return rec.record(float(t), values, np.array(at_end), x[:, None])


def test_a_split_is_confirmed_after_consecutive_samples_and_the_tracker_follows_the_branch_that_led():
    rec = Recorder(2, dx=0.21, arrest_time=40.0, split_samples=2)
    _sample(rec, 0, [1, 1], [0.0, 0.0])
    _sample(rec, 1, [2, 1], [2.0, 0.0])  # one sample with two branches: a glitch
    _sample(rec, 2, [1, 1], [0.0, 0.0])
    assert rec.band() is None and (rec.status == RUNNING).all()
    _sample(rec, 3, [2, 1], [-1.5, 0.0])
    row = _sample(rec, 4, [2, 1], [-2.0, 0.0])
    assert rec.status.tolist() == [TIP_SPLIT, RUNNING]
    assert rec.split_time[0] == 3.0 and rec.split_d[0] == 3.0 and np.isnan(rec.split_time[1])
    assert rec.split_side.tolist() == [-1, 0] and rec.split_y[0] == 0.3
    lo, hi = rec.band()
    assert lo.tolist() == [-np.inf, -np.inf] and hi.tolist() == [0.3, np.inf]  # the lower branch led
    assert "branches" in row and not {"lead_x", "lead_y", "fork_y"} & set(row)
    # sticky: one branch left, the end reached, or no motion for arrest_time: still tip_split, end remembered
    _sample(rec, 5, [1, 1], [0.0, 0.0], at_end=(True, False))
    assert rec.status.tolist() == [TIP_SPLIT, RUNNING] and rec.ended.tolist() == [True, False]
    _sample(rec, 6, [1, 1], [0.0, 0.0], at_end=(False, True))
    assert rec.status.tolist() == [TIP_SPLIT, REACHED_END]


def test_the_split_state_survives_a_checkpoint():
    rec = Recorder(2, dx=0.21, arrest_time=40.0, split_samples=3)
    for t, b in enumerate([1, 2, 2]):
        _sample(rec, t, [b, 1], [1.0, 0.0])
    host, series = rec.payload()
    back = Recorder(2, dx=0.21, arrest_time=40.0, split_samples=3)
    back.restore(host, series)
    for r in (rec, back):  # the third sample with two branches confirms it, in both
        _sample(r, 3, [2, 1], [1.0, 0.0])
    for k in ("split_time", "split_d", "split_y", "split_side", "split_streak", "status", "ended"):
        np.testing.assert_array_equal(getattr(back, k), getattr(rec, k), err_msg=k)
    assert back.status[0] == TIP_SPLIT and back.split_time[0] == 1.0


def test_a_member_that_stops_after_a_split_stays_tip_split():
    rec = Recorder(1, dx=0.21, arrest_time=2.0, split_samples=1)
    values = {"tip_x": np.array([5.0]), "tip_y": np.zeros(1), "lead_x": np.array([5.0]), "lead_y": np.ones(1),
              "branches": np.array([2.0]), "fork_y": np.zeros(1)}
    for t in range(5):
        rec.record(float(t), values, np.array([False]), np.array([[5.0]]))
    assert rec.status[0] == TIP_SPLIT and ARRESTED != TIP_SPLIT


def _forked_phi(sim, x_fork, upper_tip, lower_tip, slope=0.5):
    """phi = clip(r / 2, 0, 1), r the distance to an edge crack that forks at x_fork into two branches (xi)."""
    x, y = (c.numpy() for c in sim.grid.coords(dtype=torch.float64))
    X, Y = np.meshgrid(x, y)
    r = np.full(X.shape, np.inf)
    for (x0, y0), (x1, y1) in [((0.0, 0.0), (x_fork, 0.0)), ((x_fork, 0.0), (upper_tip, slope * (upper_tip - x_fork))),
                               ((x_fork, 0.0), (lower_tip, -slope * (lower_tip - x_fork)))]:
        ex, ey = x1 - x0, y1 - y0
        s = np.clip(((X - x0) * ex + (Y - y0) * ey) / (ex * ex + ey * ey), 0.0, 1.0)
        r = np.minimum(r, np.hypot(X - x0 - s * ex, Y - y0 - s * ey))
    return torch.from_numpy(np.clip(r / 2.0, 0, 1)).to(sim.state.phi.dtype)


def test_the_simulation_flags_a_forked_crack_and_its_tracker_stays_on_the_leading_branch():
    """The run loop's probe, recorder and band together: a forked phi field in a live simulation is counted,
    confirmed at the second sample, and from then on tip_x / tip_y follow the branch that led (here the lower
    one) even when the other one leads later; the dataset says tip_split with the split's time and fork."""
    from torchfrac import compose
    from torchfrac.simulation import Simulation

    sim = Simulation.from_config(compose(["init=released", "geometry.H=20.37", "geometry.W=39.9",
                                          "output.progress=false", "load.G0_over_Gamma0=[0.5,0.5]"]))
    one = sim.state.phi.clone()
    forked = _forked_phi(sim, 20.0, 30.0, 31.0)
    sim.state = sim.state.replace(phi=torch.stack([one[0], forked[None]]))
    for t in (1.0, 2.0):
        sim.t = t
        sim._sample()
    assert sim.status.tolist() == [RUNNING, TIP_SPLIT]
    assert sim.recorder.split_side[1] == -1 and abs(sim.recorder.split_y[1]) < 0.5
    # the upper branch now leads by 3 xi: the tracker stays on the lower one
    sim.state = sim.state.replace(phi=torch.stack([one[0], _forked_phi(sim, 20.0, 34.0, 31.0)[None]]))
    sim.t = 3.0
    sim._sample()
    assert set(sim.recorder.series.rows) == set(sim._sampled_names())  # the crash-safe stream holds every series
    ds = sim.dataset()
    tip_x, tip_y = ds.tip_x.values[1], ds.tip_y.values[1]
    assert abs(tip_x[-1] - 32.0) < 0.05 and tip_y[-1] < -4.0, (tip_x, tip_y)
    assert ds.branches.values[1].tolist() == [2.0, 2.0, 2.0] and ds.branches.values[0].tolist() == [1.0, 1.0, 1.0]
    assert ds.regime_name.values[1] == b"tip_split" and float(ds.split_time[1]) == 1.0
    assert int(ds.split_side[1]) == -1 and np.isnan(float(ds.split_time[0]))
