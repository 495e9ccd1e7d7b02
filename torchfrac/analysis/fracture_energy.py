"""The fracture-energy curve Gamma(v) of the paper (Fig. S4 inset), measured two ways.

1. :func:`fracture_energy`: the equation of motion of a straight crack, G = Gamma(v), read off every member
   while its crack accelerates: the pairs (v, G) of the samples from the first one with v >= ``v_min`` up
   to the first maximum of v (the speed smoothed over ``smooth`` samples), and never past a sample flagged
   ``reached_end`` or ``diverged``, with G the J-integral's energy
   release rate (``G``, units of Gamma_0). The pairs are binned in v; per bin each member contributes
   its mean, and the curve is the mean over members with their spread (standard deviation, min, max).
   Different loads give different v(a) but, if Gamma is a material function, the same Gamma(v).
2. :func:`steady_fracture_energy`: a crack that runs at a steady speed v_ss, with steady fields about it, takes
   per unit advance what it leaves behind as the band's surface energy plus what it dissipates: Gamma(v_ss).
   A member counts as steady when the relative spread of v over the last ``tail`` of its samples is below
   ``tolerance`` *and* the window's kinetic plus elastic energy grows by less than ``field_tolerance`` G0 per
   unit advance over those samples. A steady speed alone is not enough: near c_s the speed is steady long
   before the fields are (at H = W = 300 xi the window's T + U still grows by ~1 Gamma_0 per unit advance
   after 2.5 H of travel at a speed steady to 1 %; docs/notes/energy-budget-full-size.md), and G0 is only an
   upper bound: in a treadmill part of it leaves through the window's ends (the wake's waves, absorbed in the
   sponges, and its strain) and never reaches the tip. Compare ``G_mean``, the J-integral.
3. :func:`crack_budget`: where G0 goes per unit crack advance over the tail, from the run's energy series (the
   crack's take, the fields' growth, the ends), the measurement behind 2.

Only numpy and xarray: a dataset written by torchfrac (or anything with the same variable names) is
enough.
"""

from __future__ import annotations

import numpy as np
import xarray as xr

from torchfrac.analysis._flags import attrs, free_samples, member_series
from torchfrac.analysis.wake import band_energy
from torchfrac.derived import GAMMA0_OVER_ECXI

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


FIELD_TOLERANCE = 0.05
"""Largest growth of the window's kinetic plus elastic energy per unit advance, as a fraction of G0, with which
:func:`steady_fracture_energy` still counts a crack's fields as steady."""

_BUDGET_SERIES = ("d", "dissipated_energy", "kinetic_energy", "elastic_energy", "surface_energy", "treadmill_energy")


def crack_budget(ds: xr.Dataset, tail: float = 0.3, between: tuple[float, float] | None = None) -> xr.Dataset:
    """Where the load's energy goes per unit crack advance, per member, over the last ``tail`` of the samples, or
    over those at ``between`` = (t0, t1) tau where given (either way those with every series finite, up to the
    member's first ``reached_end`` or ``diverged``): the changes of the run's energy series between the first
    and last of them divided by the crack's advance d, in Gamma_0.

    - ``dissipation`` D: the phase field's dissipation 2D (and the void quench's share) per unit advance;
    - ``band``: in a treadmill the surface energy the band keeps per unit length of crack (:func:`band_energy`,
      mean over the samples; it includes the quenched noise's, ~0.02 Gamma_0 at noise 1e-3), elsewhere the
      growth of the surface energy per unit advance;
    - ``taken`` = band + D: the fracture energy the crack takes, Gamma at its speed once the fields are steady;
    - ``field_growth`` F: the growth of the kinetic plus elastic energy per unit advance (a treadmill's window
      only; zero for fields in steady motion about the tip);
    - ``inflow`` N: the treadmill's net exchange per unit advance (G0 entering as stretched material, less the
      dropped wake and the waves the end layers absorb);
    - ``ends`` = G0 - N - band: what leaves through the window's ends besides the band (the wake's strain and
      waves): the part of G0 the crack never gets;
    - ``residual`` = N + ramp work - D - F - surface growth: the energy identity's error over the samples (0 when
      exact; the load ramp's work per unit advance counts where the samples reach into it).

    NaN where a series is missing or the crack did not advance; F, N, ends and residual NaN outside a treadmill.
    """
    n, nm = ds.sizes["time"], ds.sizes["member"]
    i0 = int((1.0 - tail) * n)
    series = {k: member_series(ds, k) for k in _BUDGET_SERIES}
    ramp = np.nan_to_num(member_series(ds, "ramp_work"))  # none recorded: no ramp
    treadmill = ds.attrs.get("geometry") == "treadmill"
    band = band_energy(ds).transpose("member", "time").values if "surface_energy" in ds else np.full((nm, n), np.nan)
    G0 = (np.asarray(ds["G0_over_Gamma0"].values, dtype=np.float64) if "G0_over_Gamma0" in ds
          else np.full(nm, np.nan))
    free = free_samples(ds)
    names = ("dissipation", "band", "taken", "field_growth", "inflow", "ends", "residual")
    out = {k: np.full(nm, np.nan) for k in names}
    if between is not None:
        t = np.asarray(ds["time"].values, dtype=np.float64)
        inside = (t >= between[0] - 1e-9) & (t <= between[1] + 1e-9)
    else:
        inside = np.arange(n) >= i0
    for m in range(nm):
        ok = np.all([np.isfinite(x[m]) for x in series.values()], axis=0) & inside & (np.arange(n) < free[m])
        idx = np.flatnonzero(ok)
        if idx.size < 2:
            continue
        a, b = int(idx[0]), int(idx[-1])
        advance = series["d"][m, b] - series["d"][m, a]
        if not advance > 0:
            continue
        rate = {k: float(x[m, b] - x[m, a]) / (advance * GAMMA0_OVER_ECXI) for k, x in series.items()}
        D, S = rate["dissipated_energy"], rate["surface_energy"]
        out["dissipation"][m] = D
        out["band"][m] = float(np.nanmean(band[m, idx])) if treadmill else S
        out["taken"][m] = out["band"][m] + D
        if treadmill:
            F, N = rate["kinetic_energy"] + rate["elastic_energy"], rate["treadmill_energy"]
            out["field_growth"][m], out["inflow"][m] = F, N
            out["ends"][m] = G0[m] - N - out["band"][m]
            R = float(ramp[m, b] - ramp[m, a]) / (advance * GAMMA0_OVER_ECXI)
            out["residual"][m] = N + R - D - F - S
    long = {
        "dissipation": "dissipation (2D and the void quench) per unit crack advance",
        "band": "surface energy the band keeps per unit length of crack (treadmill; elsewhere its growth per unit "
                "advance)",
        "taken": "energy the crack takes per unit advance: band plus dissipation",
        "field_growth": "growth of the window's kinetic plus elastic energy per unit crack advance",
        "inflow": "treadmill's net energy exchange per unit crack advance",
        "ends": "energy leaving through the window's ends per unit advance besides the band: G0 - inflow - band",
        "residual": "energy identity's error per unit advance: inflow + ramp work - dissipation - field growth - "
                    "surface growth",
    }
    if between is None:
        over, span = f"over the last {tail:.0%} of the samples", {"tail": tail}
    else:
        over, span = f"over t = {between[0]:g}-{between[1]:g} tau", {"between_tau": list(between)}
    return xr.Dataset({k: ("member", out[k], attrs("Gamma_0", f"{long[k]}, {over}")) for k in names},
                      coords={"member": ds["member"].values} if "member" in ds.coords else None,
                      attrs={"title": "energy budget per unit crack advance (torchfrac.analysis.crack_budget)", **span})


def steady_fracture_energy(ds: xr.Dataset, tail: float = 0.3, tolerance: float = 0.01,
                           field_tolerance: float = FIELD_TOLERANCE) -> xr.Dataset:
    """Gamma(v_ss) of members whose crack runs at a steady speed with steady fields (module doc).

    Per member: ``v_ss`` (mean v over the last ``tail`` of the samples), ``v_ss_std``, ``speed_steady``
    (relative spread below ``tolerance``), ``field_growth`` (:func:`crack_budget`), ``fields_steady``
    (|field_growth| below ``field_tolerance`` G0), ``steady`` (both), ``taken`` (the crack's take per unit advance: ``band``
    plus ``dissipation``), ``Gamma`` = taken where steady (NaN elsewhere), ``ends`` (the part of G0 that
    leaves through the window's ends) and the J-integral's ``G_mean`` over the same samples for comparison.
    """
    n = ds.sizes["time"]
    sl = slice(int((1.0 - tail) * n), None)
    v = ds["v"].values[:, sl]
    vss = np.nanmean(v, axis=1)
    vstd = np.nanstd(v, axis=1)
    speed_steady = (vstd / np.where(vss > 0, vss, np.nan)) < tolerance
    G0 = ds["G0_over_Gamma0"].values.astype(np.float64)
    Gm = np.nanmean(ds["G"].values[:, sl], axis=1) if "G" in ds else np.full(G0.shape, np.nan)
    budget = crack_budget(ds, tail)
    F = budget["field_growth"].values
    with np.errstate(invalid="ignore"):
        fields_steady = np.abs(F) < field_tolerance * G0  # False where F is not known
    steady = speed_steady & fields_steady
    taken = budget["taken"].values

    return xr.Dataset(
        {"v_ss": ("member", vss, attrs("c_s", f"mean crack speed over the last {tail:.0%} of the samples")),
         "v_ss_std": ("member", vstd, attrs("c_s", "standard deviation of the speed over those samples")),
         "speed_steady": ("member", speed_steady, attrs("1", f"relative spread of the speed below {tolerance}")),
         "field_growth": budget["field_growth"],
         "fields_steady": ("member", fields_steady,
                           attrs("1", f"|field_growth| below {field_tolerance} G0 (False where not known)")),
         "steady": ("member", steady, attrs("1", f"speed steady and |field_growth| below {field_tolerance} G0")),
         "taken": budget["taken"],
         "band": budget["band"],
         "dissipation": budget["dissipation"],
         "ends": budget["ends"],
         "Gamma": ("member", np.where(steady, taken, np.nan),
                   attrs("Gamma_0", "Gamma(v_ss): the energy a steady crack takes per unit advance")),
         "G_mean": ("member", Gm, attrs("Gamma_0", "mean J-integral G over the same samples"))},
        coords={"member": ds["member"].values, "G0_over_Gamma0": ("member", G0, attrs("1", "load G_0 / Gamma_0"))},
        attrs={"title": "fracture energy of steady cracks, Gamma(v_ss) (torchfrac.analysis.steady_fracture_energy)",
               "tail": tail, "tolerance": tolerance, "field_tolerance": field_tolerance},
    )
