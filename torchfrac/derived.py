"""The series a run derives from its sampled ones, and the constants they need (numpy only).

A run samples the tip position, the energies and the J-integral's contour parts at each output interval;
the speeds (c_s), G and G_steady (Gamma_0), the energy identity's error and a centred crack's second-tip
speed and length are derived from those. Two places derive them, and both call :func:`derive_series`:
the recorder when it writes ``run.nc`` at the end of a run, and
:func:`torchfrac.output.stream.read_partial` when it reads the ``run.partial.nc`` stream of a run in
progress (or of one that crashed). The numbers are therefore the same. This module imports numpy only,
so analysis and output code use it without torch.
"""

from __future__ import annotations

import numpy as np

PARTS = ("J_Ax", "J_Ay", "J_B", "J_Cx", "J_Cy")
"""The J-integral's contour parts: A = oint (U+T) n, B = oint s_ij (du_i/dt) n_j, C = -oint s_ij n_j grad u_i."""

TIP_JUMP_SPEED = 2.0
"""c_s: a tip displacement between two samples faster than this is the tracker moving to another tip (to a
branch's at a split, whose tip lies a few xi off the parent's path), not a crack's motion; the speeds (and G)
whose central difference spans such a step are NaN (docs/numerics.md, "Speeds across a tracker jump")."""

SPLIT_V_SAMPLES = 5
"""split_v: the mean speed over this many samples ending at split_time (the tracker may jump after it)."""


def _profile_slope(p: np.ndarray) -> np.ndarray:
    """sqrt(1 - g(phi)), g = 4 phi^3 - 3 phi^4: the slope of the 1D equilibrium crack profile."""
    g = 4 * p**3 - 3 * p**4
    return np.sqrt(np.clip(1.0 - g, 0.0, None))


def fracture_energy_integral() -> float:
    """``I = int_0^1 sqrt(1 - g(phi)) dphi`` (Gamma_0 = 4 I e_c xi)."""
    x, w = np.polynomial.legendre.leggauss(64)
    p = 0.5 * (x + 1.0)
    return float(0.5 * np.sum(w * _profile_slope(p)))


I_GAMMA = fracture_energy_integral()
GAMMA0_OVER_ECXI = 4.0 * I_GAMMA  # 2.8663


def energy_balance(total, ramp_work, treadmill_energy) -> np.ndarray:
    """E = total_energy - ramp_work - treadmill_energy (e_c xi^2): conserved by the scheme up to its time error."""
    return np.asarray(total, dtype=np.float64) - np.asarray(ramp_work) - np.asarray(treadmill_energy)


def energy_error(E, E_ref) -> np.ndarray:
    """Relative error of the energy identity (E - E_ref) / |E_ref|, E from :func:`energy_balance` and E_ref its
    value at the first sample (broadcast against E); 0 where E_ref = 0 (an unloaded strip)."""
    ref = np.asarray(E_ref, dtype=np.float64)
    return (np.asarray(E, dtype=np.float64) - ref) / np.where(ref != 0.0, np.abs(ref), np.inf)


def energy_release_rate(parts: dict, vx, vy, v_min: float = 1e-6):
    """``(G, G_steady)`` (e_c xi) from the contour parts and the tip velocity (vx, vy in xi/tau).

    Works on numpy arrays or tensors of matching shapes. G is NaN where |V| < v_min (xi/tau); G_steady
    takes e = (1, 0) there (a crack at rest: Rice's J).
    """
    vx = np.asarray(vx, dtype=np.float64)
    vy = np.asarray(vy, dtype=np.float64)
    speed = np.hypot(vx, vy)
    moving = speed >= v_min
    safe = np.where(moving, speed, 1.0)
    ex = np.where(moving, vx / safe, 1.0)
    ey = np.where(moving, vy / safe, 0.0)
    Ax, Ay, Bp, Cx, Cy = (np.asarray(parts[k], dtype=np.float64) for k in PARTS)
    G = np.where(moving, (Ax * vx + Ay * vy + Bp) / safe, np.nan)
    G_steady = Ax * ex + Ay * ey + Cx * ex + Cy * ey
    return G, G_steady


def trailing_mean(values: np.ndarray, i: int, samples: int) -> float:
    """Mean of the finite ``values`` over the ``samples`` samples ending at sample i (NaN if none)."""
    window = values[max(0, i - samples + 1):i + 1]
    window = window[np.isfinite(window)]
    return float(window.mean()) if window.size else float("nan")


def jump_mask(time: np.ndarray, x: np.ndarray, y: np.ndarray, cs: np.ndarray) -> np.ndarray:
    """[B, T] True at the samples whose central difference (one-sided at the ends) spans a step of the tip
    (x, y [B, T] in xi, ``time`` [T] in tau) faster than :data:`TIP_JUMP_SPEED` c_s (``cs`` [B, 1] in xi/tau)."""
    x, y = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
    mask = np.zeros(x.shape, dtype=bool)
    if x.shape[-1] < 2:
        return mask
    step = np.hypot(np.diff(x, axis=-1), np.diff(y, axis=-1)) / np.diff(time)
    fast = step > TIP_JUMP_SPEED * cs
    mask[..., 1:] |= fast
    mask[..., :-1] |= fast
    return mask


def derive_series(time: np.ndarray, series: dict[str, np.ndarray], beta: np.ndarray) -> dict[str, np.ndarray]:
    """``series`` ({name: [B, T]}, the sampled ones) with the derived ones added.

    - ``vx``, ``vy``, ``v`` (c_s): central differences of tip_x, tip_y in ``time`` (tau), one-sided at the ends,
      divided by each member's ``beta`` [B] (c_s in xi/tau); NaN at the samples whose difference spans a
      tracker jump (:func:`jump_mask`);
    - ``G``, ``G_steady`` (Gamma_0) from the contour parts (:func:`energy_release_rate`; G NaN below
      1e-3 c_s);
    - ``energy_error`` (1) when the energies, the ramp's work and the treadmill's exchange are there;
    - ``left_v`` (c_s) and ``crack_length`` (xi) when a second tip (``left_tip_x``, ``left_tip_y``) is.
    """
    t = np.asarray(time, dtype=np.float64)
    s = dict(series)
    cs = np.asarray(beta, dtype=np.float64)[:, None]

    def rate(x):
        return np.gradient(x, t, axis=1) if len(t) >= 2 else np.zeros_like(x)

    jumped = jump_mask(t, s["tip_x"], s["tip_y"], cs)
    vx, vy = (np.where(jumped, np.nan, rate(s[k])) for k in ("tip_x", "tip_y"))  # xi/tau
    s.update(vx=vx / cs, vy=vy / cs, v=np.hypot(vx, vy) / cs)
    G, Gs = energy_release_rate(s, vx, vy, v_min=1e-3 * float(np.min(cs)))
    s.update(G=G / GAMMA0_OVER_ECXI, G_steady=Gs / GAMMA0_OVER_ECXI)
    if {"total_energy", "ramp_work", "treadmill_energy"} <= s.keys():
        E = energy_balance(s["total_energy"], s["ramp_work"], s["treadmill_energy"])
        s["energy_error"] = energy_error(E, E[:, :1])
    if "left_tip_x" in s:
        left_jumped = jump_mask(t, s["left_tip_x"], s["left_tip_y"], cs)
        s["left_v"] = np.where(left_jumped, np.nan, np.hypot(rate(s["left_tip_x"]), rate(s["left_tip_y"])) / cs)
        s["crack_length"] = s["tip_x"] - s["left_tip_x"]
    return s


def split_record(time: np.ndarray, v: np.ndarray, state: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The per-member split variables of a run (split_time, split_d, split_v, split_y, split_side) from the
    recorder's member ``state`` (:meth:`torchfrac.recording.Recorder.member_state`) and the speed ``v`` [B, T]."""
    split = {k: state[k] for k in ("split_time", "split_d", "split_y", "split_side")}
    split["split_v"] = split_speed(time, v, state["split_time"])
    return split


def split_speed(time: np.ndarray, v: np.ndarray, split_time: np.ndarray) -> np.ndarray:
    """``split_v`` [B] (c_s): the mean of ``v`` [B, T] over the :data:`SPLIT_V_SAMPLES` samples ending at each
    member's ``split_time`` [B] (tau); NaN for a member that did not split."""
    out = np.full(len(split_time), np.nan)
    for b in np.flatnonzero(np.isfinite(split_time)):
        out[b] = trailing_mean(v[b], int(np.searchsorted(time, split_time[b])), SPLIT_V_SAMPLES)
    return out
