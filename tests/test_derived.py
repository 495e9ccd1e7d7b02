"""torchfrac.derived: the speeds derived from the tip path, and their mask across a tracker jump."""

from __future__ import annotations

import numpy as np

from torchfrac.derived import TIP_JUMP_SPEED, derive_series, jump_mask

BETA = np.array([0.28])


def _series(x: np.ndarray, y: np.ndarray) -> dict[str, np.ndarray]:
    parts = {k: np.ones((1, x.size)) for k in ("J_Ax", "J_Ay", "J_B", "J_Cx", "J_Cy")}
    return {"tip_x": x[None], "tip_y": y[None], **parts}


def test_a_steady_crack_has_its_speed_everywhere():
    t = np.arange(200.0)
    x = 10.0 + 0.9 * BETA[0] * t
    s = derive_series(t, _series(x, np.zeros_like(t)), BETA)
    assert np.allclose(s["v"], 0.9) and np.allclose(s["vy"], 0.0)
    assert not jump_mask(t, x[None], np.zeros((1, t.size)), BETA[:, None]).any()


def test_the_step_to_a_branch_tip_masks_only_the_speeds_across_it():
    """At a split the tracker moves from the parent's tip (y = 0) to the followed branch's, 2 xi below."""
    t = np.arange(200.0)
    x = 10.0 + 0.5 * BETA[0] * t
    y = np.where(t >= 120, -2.0 - 0.01 * (t - 120), 0.0)
    s = derive_series(t, _series(x, y), BETA)
    bad = np.flatnonzero(~np.isfinite(s["v"][0]))
    assert bad.tolist() == [119, 120]
    assert np.isnan(s["G"][0, bad]).all() and np.isnan(s["vx"][0, bad]).all()
    ok = np.isfinite(s["v"][0])
    assert np.all(s["v"][0, ok] < 0.6) and np.allclose(s["vx"][0, ok], 0.5)


def test_the_threshold_is_a_speed_so_it_does_not_depend_on_the_sampling():
    for dt in (0.1, 1.0, 10.0):
        t = np.arange(50) * dt
        x = 1.5 * TIP_JUMP_SPEED * BETA[0] * t  # a real 3 c_s motion would be masked at any sampling
        assert jump_mask(t, x[None], np.zeros((1, t.size)), BETA[:, None]).all()
        x = 0.95 * BETA[0] * t
        assert not jump_mask(t, x[None], np.zeros((1, t.size)), BETA[:, None]).any()


def test_a_diverged_member_nan_path_is_not_a_jump():
    t = np.arange(20.0)
    x = 0.9 * BETA[0] * t
    x[12:] = np.nan
    mask = jump_mask(t, x[None], np.zeros((1, t.size)), BETA[:, None])
    assert not mask.any()
