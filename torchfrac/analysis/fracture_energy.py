"""The fracture-energy curve Gamma(v) of the paper (Fig. S4 inset), measured two ways.

1. :func:`fracture_energy`: the equation of motion of a straight crack, G = Gamma(v), read off every member
   while its crack accelerates: the pairs (v, G) of the samples from the first one with v >= ``v_min`` up
   to the first maximum of v (the speed smoothed over ``smooth`` samples), and never past a sample flagged
   ``reached_end`` or ``diverged``, with G the J-integral's energy
   release rate (``G``, units of Gamma_0). The pairs are binned in v; per bin each member contributes
   its mean, and the curve is the mean over members with their spread (standard deviation, min, max).
   Different loads give different v(a) but, if Gamma is a material function, the same Gamma(v).
2. :func:`steady_fracture_energy`: a crack that runs at a steady speed v_ss in a long strip or treadmill
   takes the energy G0 per unit advance, so Gamma(v_ss) = G0 (energy balance). A member counts as
   steady when the relative spread of v over the last ``tail`` of its samples is below ``tolerance``.
   This holds only in a steady state: in small strips the fields about the tip keep growing for about 10 H
   of travel, and strong quenched noise adds its own dissipation and widens the band behind the tip
   (docs/notes/energy-budget-small-treadmills.md); compare ``G_mean``, the J-integral.

Only numpy and xarray: a dataset written by torchfrac (or anything with the same variable names) is
enough.
"""

from __future__ import annotations

import numpy as np
import xarray as xr

from torchfrac.analysis._flags import attrs, free_samples

V_BINS = np.round(np.arange(0.0, 1.2001, 0.02), 6)
"""Default bin edges of v (c_s)."""


def _smooth(x: np.ndarray, k: int) -> np.ndarray:
    if k <= 1 or x.size < k:
        return x
    pad = np.pad(x, (k // 2, k - 1 - k // 2), mode="edge")
    return np.convolve(pad, np.ones(k) / k, mode="valid")


def accelerating_samples(v: np.ndarray, G: np.ndarray, v_min: float = 0.05, smooth: int = 5) -> np.ndarray:
    """Indices of one member's samples in its accelerating phase: from the first sample with v >= v_min to the
    first maximum of the smoothed speed, where v and G are finite."""
    ok = np.isfinite(v) & np.isfinite(G)
    vs = _smooth(np.where(np.isfinite(v), v, 0.0), smooth)
    start = np.flatnonzero(vs >= v_min)
    if start.size == 0:
        return np.array([], dtype=int)
    i0 = int(start[0])
    falling = np.flatnonzero(np.diff(vs[i0:]) < 0)
    i1 = i0 + (int(falling[0]) + 1 if falling.size else vs.size - i0)
    idx = np.arange(i0, i1)
    return idx[ok[idx]]


def fracture_energy(ds: xr.Dataset, v_bins: np.ndarray | None = None, v_at: float = 0.92, v_min: float = 0.05,
                    smooth: int = 5, G: str = "G") -> xr.Dataset:
    """Gamma(v) from the accelerating phase of every member (module doc).

    Returns a Dataset with the pairs (dims ``pair``: ``pair_v``, ``pair_G``, ``pair_member``), the binned curve
    (dim ``v``, the bin centres: ``Gamma``, ``Gamma_std``, ``Gamma_min``, ``Gamma_max``, ``n_members``,
    ``n_samples``) and ``Gamma_vc_over_Gamma0``, the curve interpolated at ``v_at`` (c_s; NaN outside it).
    """
    edges = V_BINS if v_bins is None else np.asarray(v_bins, dtype=np.float64)
    centres = 0.5 * (edges[1:] + edges[:-1])
    vv, GG, mm = [], [], []
    free = free_samples(ds)
    for m in range(ds.sizes["member"]):
        v = np.asarray(ds["v"].transpose("member", "time").values[m, :free[m]], dtype=np.float64)
        g = np.asarray(ds[G].transpose("member", "time").values[m, :free[m]], dtype=np.float64)
        idx = accelerating_samples(v, g, v_min, smooth)
        vv.append(v[idx])
        GG.append(g[idx])
        mm.append(np.full(idx.size, m))
    pv, pG, pm = (np.concatenate(a) if a else np.array([]) for a in (vv, GG, mm))
    nb, nm = centres.size, ds.sizes["member"]
    member_mean = np.full((nm, nb), np.nan)
    counts = np.zeros(nb, dtype=np.int64)
    which = np.digitize(pv, edges) - 1
    for b in range(nb):
        sel = which == b
        counts[b] = int(sel.sum())
        for m in np.unique(pm[sel]):
            member_mean[int(m), b] = float(np.mean(pG[sel & (pm == m)]))
    n_members = np.isfinite(member_mean).sum(axis=0)

    def per_bin(f):
        return np.array([f(member_mean[:, b]) if n_members[b] else np.nan for b in range(nb)])

    gamma, std, gmin, gmax = (per_bin(f) for f in (np.nanmean, np.nanstd, np.nanmin, np.nanmax))
    have = np.isfinite(gamma)
    at = float(np.interp(v_at, centres[have], gamma[have])) if have.sum() >= 2 and \
        centres[have][0] <= v_at <= centres[have][-1] else float("nan")

    out = xr.Dataset(
        {
            "pair_v": ("pair", pv, attrs("c_s", "crack speed of a sample in an accelerating phase")),
            "pair_G": ("pair", pG, attrs("Gamma_0", f"energy release rate ({G}) of that sample")),
            "pair_member": ("pair", pm.astype(np.int64), attrs("1", "member the sample belongs to")),
            "Gamma": ("v", gamma, attrs("Gamma_0",
                                        "fracture energy Gamma(v): mean over members of their mean G in the bin")),
            "Gamma_std": ("v", std, attrs("Gamma_0", "standard deviation between the members' mean G in the bin")),
            "Gamma_min": ("v", gmin, attrs("Gamma_0", "smallest member mean G in the bin")),
            "Gamma_max": ("v", gmax, attrs("Gamma_0", "largest member mean G in the bin")),
            "n_members": ("v", n_members.astype(np.int64), attrs("1", "members with samples in the bin")),
            "n_samples": ("v", counts, attrs("1", "samples in the bin")),
            "Gamma_vc_over_Gamma0": ((), at, attrs(
                "1", f"Gamma(v = {v_at} c_s) / Gamma_0, interpolated in the binned curve")),
        },
        coords={"v": ("v", centres, attrs("c_s", "crack speed (bin centre)")),
                "v_lower": ("v", edges[:-1], attrs("c_s", "lower edge of the speed bin")),
                "v_upper": ("v", edges[1:], attrs("c_s", "upper edge of the speed bin"))},
        attrs={"title": "fracture energy Gamma(v) from accelerating cracks (torchfrac.analysis.fracture_energy)",
               "v_at": v_at, "v_min": v_min, "smooth": smooth, "G_variable": G},
    )
    return out


def steady_fracture_energy(ds: xr.Dataset, tail: float = 0.3, tolerance: float = 0.01) -> xr.Dataset:
    """Gamma(v_ss) = G0 of members whose crack runs at a steady speed (module doc).

    Per member: ``v_ss`` (mean v over the last ``tail`` of the samples), ``v_ss_std``, ``steady``
    (relative spread below ``tolerance``), ``Gamma`` = G0/Gamma0 (NaN where not steady), and the J-integral's
    ``G_mean`` over the same samples for comparison.
    """
    n = ds.sizes["time"]
    sl = slice(int((1.0 - tail) * n), None)
    v = ds["v"].values[:, sl]
    vss = np.nanmean(v, axis=1)
    vstd = np.nanstd(v, axis=1)
    steady = (vstd / np.where(vss > 0, vss, np.nan)) < tolerance
    G0 = ds["G0_over_Gamma0"].values.astype(np.float64)
    Gm = np.nanmean(ds["G"].values[:, sl], axis=1) if "G" in ds else np.full(G0.shape, np.nan)

    return xr.Dataset(
        {"v_ss": ("member", vss, attrs("c_s", f"mean crack speed over the last {tail:.0%} of the samples")),
         "v_ss_std": ("member", vstd, attrs("c_s", "standard deviation of the speed over those samples")),
         "steady": ("member", steady, attrs("1", f"relative spread of the speed below {tolerance}")),
         "Gamma": ("member", np.where(steady, G0, np.nan), attrs("Gamma_0", "Gamma(v_ss) = G0 by energy balance")),
         "G_mean": ("member", Gm, attrs("Gamma_0", "mean J-integral G over the same samples"))},
        coords={"member": ds["member"].values, "G0_over_Gamma0": ("member", G0, attrs("1", "load G_0 / Gamma_0"))},
        attrs={"title": "fracture energy at steady speed, Gamma(v_ss) = G0 (torchfrac.analysis.steady_fracture_energy)",
               "tail": tail, "tolerance": tolerance},
    )
