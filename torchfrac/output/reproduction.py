"""The paper's claims measured from run datasets: the rows of docs/reproduction.md (numpy, xarray; no torch).

Chen, Bouchbinder & Karma, Nature Physics 13, 1186 (2017). Each :class:`Claim` names the experiment presets it
reads (``small``: the 2-core presets, ``full``: the paper's grids) and a function of those runs' members
(:class:`torchfrac.output.figures.Member`) that returns a :class:`Measurement`: the value as text, one key number
with its uncertainty, and a verdict:

- ``agrees`` / ``disagrees``: the runs show the claim, and the measured number is inside / outside the band the
  claim's ``test`` states (the band is printed beside it);
- ``partly``: some members agree, some not (the text says which);
- ``not shown``: the runs ran but cannot show the claim (a crack that never oscillates has no v_c);
- ``not run``: no run of the presets is there.

Numerics checks (issue 16): every run is repeated under the :data:`VARIANTS` (dt/4 without the breaking-rate
limit, the next finer grid, J_min = 0.1; and, for the presets whose crack oscillates, a batch of noise seeds whose
spread is the ensemble's uncertainty). :func:`moved` says whether a claim's answer changes between
the base run and a variant: another verdict, or a key number that differs by more than the uncertainties and the
claim's ``tolerance``. A claim that moves is reported as moving, not as agreement.

Units: lengths xi, speeds c_s, G and Gamma in Gamma_0 (so Gamma/mu = (Gamma/Gamma_0) ell0 in xi).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import xarray as xr

from torchfrac.analysis import analyse_until, crack_budget, fracture_energy, steady_fracture_energy, widening
from torchfrac.analysis.kink import RISE, own_wiggle_history
from torchfrac.analysis.kink import WINDOW as KINK_WINDOW
from torchfrac.derived import GAMMA0_OVER_ECXI, energy_balance
from torchfrac.output.figures import Member, MissingData, linear_fit, members, onset_G, onset_index, wavelength_points

Runs = Mapping[str, Sequence[xr.Dataset]]
"""Opened runs by preset name (one Dataset per job of its sweep)."""

VERDICTS = ("agrees", "disagrees", "partly", "not shown", "not run")

RAYLEIGH = 0.933
"""c_R / c_s of the incompressible solid (paper: v_c at ell0/xi = 1.45 lies above it)."""


@dataclass(frozen=True)
class Variant:
    """A numerics check: how a run's overrides change (from its H, W, dx, dt) and what it switches off;
    ``presets``: the presets it is run for (empty: every preset)."""

    name: str
    description: str
    overrides: Callable[[float, float, float, float], list[str]]
    presets: tuple[str, ...] = ()
    default: bool = True
    """Whether scripts/studies/reproduce.py runs it unless told which checks to run (``dt2`` and ``w150`` are the
    full-size campaign's own checks, issue 43)."""
    study: bool = False
    """A study of a run from a point of it (the kink studies: a perturbed path), reported under its base run,
    not a numerics check whose answers are compared with the base run's."""

    def applies(self, preset: str) -> bool:
        """Whether this check is run for ``preset``."""
        return not self.presets or preset in self.presets


def _cells(length: float, dx: float) -> str:
    """The length rounded to whole cells of dx (xi), as an override value."""
    return f"{round(length / dx) * dx:.6g}"


FINER_GRIDS = (0.15, 0.105)
"""The grid ladder of docs/notes/small-strip-regimes.md ("Finer grid") and docs/notes/third-grid.md: Delta 0.21 ->
0.15 -> 0.105 xi."""

FINE_DT_PER_DX = 0.0025 / 0.15
"""The largest dt/Delta (tau/xi) of the finer grids' runs (fig2_small_fine: dt = 0.0025 tau on Delta = 0.15 xi)."""


def _cells_across(H: float, dx: float, fine: float) -> str:
    """H (xi) on the grid ``fine``, rounded to the whole number of cells nearest H/fine that has the parity of
    the base grid's H/dx, so that the crack line stays where it was (between node rows for an odd number,
    on a node row for an even one; docs/numerics.md "Geometry, loading, initial state")."""
    n = H / fine
    cells = round(n)
    if cells % 2 != round(H / dx) % 2:
        cells += 1 if n > cells else -1
    return f"{cells * fine:.6g}"


def _fine(H: float, W: float, dx: float, dt: float) -> list[str]:
    """The next finer grid of :data:`FINER_GRIDS` (0.7 of Delta below it), H to whole cells of the base's
    parity (the crack line between rows stays between rows), W to whole cells, dt scaled with Delta and at most
    FINE_DT_PER_DX Delta (at dt = 0.005 the finer grid's phi-field limit is 0.9 of that step and the energy
    identity off by 10 %, docs/notes/small-strip-regimes.md "Finer grid"), the breaking-rate limit off."""
    fine = next((g for g in FINER_GRIDS if g < dx - 1e-9), round(0.7 * dx, 6))
    step = min(dt * fine / dx, FINE_DT_PER_DX * fine)
    return [f"grid.dx={fine:g}", f"geometry.H={_cells_across(H, dx, fine)}", f"geometry.W={_cells(W, fine)}",
            f"time.dt={step:.6g}", "time.phi_keep=0"]


JMIN_DT_PER_DX = 0.003 / 0.21
"""The largest dt/Delta (tau/xi) at J_min = 0.1: 0.003 tau on Delta = 0.21 xi, just under the wake limit there
(docs/numerics.md, "The wake limit"), which falls in proportion to Delta (0.0022 tau on 0.15, 0.0015 on 0.105)."""


def _jmin(H: float, W: float, dx: float, dt: float) -> list[str]:
    """J_min = 0.1 and dt halved until it is at most JMIN_DT_PER_DX Delta (the wake's stability limit at that
    cutoff: fig2_small_fine's jmin run at dt = 0.0025 tau on Delta = 0.15 xi, above that grid's 0.0022, diverged)."""
    while dt > JMIN_DT_PER_DX * dx:
        dt /= 2
    return ["material.J_min=0.1", f"time.dt={dt:.6g}"]


WINDOW_150 = 150.0
"""The ``w150`` check's window length W (xi): issue 43's "a W = 150 xi window beside it may halve the later runs'
cost", used only where the comparison with the paper's W shows the same v(d), onset and lambda."""


KINK_OFFSET = 0.5
"""xi the ``kink`` studies kick the path sideways by (issue 43: 0.1-1 xi; run 1's studies took 0.5 and 1)."""


ENSEMBLE_SEEDS = (0, 1, 2)
"""The noise seeds of the ``seeds`` check, run as one batch."""

ENSEMBLE_PRESETS = ("fig2_small_fine", "fig2")
"""The presets the ``seeds`` check runs: those with an oscillating member (docs/presets.md), whose v_c, lambda and A
an ensemble over the quenched noise gives an uncertainty to; a straight or splitting preset's seeds cost as much
and add no number."""


def _seeds(H: float, W: float, dx: float, dt: float) -> list[str]:
    """The preset's members once per seed of :data:`ENSEMBLE_SEEDS` (the batch is their product)."""
    return [f"noise.seed=[{','.join(map(str, ENSEMBLE_SEEDS))}]"]


VARIANTS: dict[str, Variant] = {
    "base": Variant("base", "the preset as it is", lambda H, W, dx, dt: []),
    "jmin": Variant("jmin", "J_min = 0.1 (the 1/J^2 regularisation's cutoff halved), dt halved to <= Delta/70 "
                    "tau/xi (the wake limit at that cutoff)", _jmin),
    "dt4": Variant("dt4", "dt/4, breaking-rate limit off (time.phi_keep=0)",
                   lambda H, W, dx, dt: [f"time.dt={dt / 4:.6g}", "time.phi_keep=0"]),
    "dt2": Variant("dt2", "dt/2, breaking-rate limit off (time.phi_keep=0)",
                   lambda H, W, dx, dt: [f"time.dt={dt / 2:.6g}", "time.phi_keep=0"], default=False),
    "w150": Variant("w150", "the treadmill window shortened to W = 150 xi (whole cells), the tip at the same "
                    "fraction of it: whether a window half the paper's gives the same v(d), onset and lambda",
                    lambda H, W, dx, dt: [f"geometry.W={_cells(WINDOW_150, dx)}"], default=False),
    "fine": Variant("fine", "the next finer grid (Delta 0.21 -> 0.15 -> 0.105 xi), dt with Delta and <= Delta/60 "
                    "tau/xi, breaking-rate limit off", _fine),
    "kink": Variant("kink", f"the path kicked {KINK_OFFSET:g} xi sideways (kick.offset) from the base run's end and "
                    "run on: whether a straight crack is stable", lambda H, W, dx, dt: [f"kick.offset={KINK_OFFSET:g}"],
                    default=False, study=True),
    "kink_nosponge": Variant("kink_nosponge", f"the kink study ({KINK_OFFSET:g} xi) with the treadmill's absorbing "
                             "end layers off (geometry.sponge_strength=0; the paper mentions none)",
                             lambda H, W, dx, dt: [f"kick.offset={KINK_OFFSET:g}", "geometry.sponge_strength=0"],
                             default=False, study=True),
    "seeds": Variant("seeds", f"noise seeds {', '.join(map(str, ENSEMBLE_SEEDS))} as one batch (seed 0 is the base "
                     "run's member), for the presets whose crack oscillates", _seeds, ENSEMBLE_PRESETS),
}
"""The numerics checks of issue 16, by name; ``base`` is the preset itself."""


@dataclass(frozen=True)
class Measurement:
    """One claim measured on one set of runs: ``value`` (text with units), the key ``number`` and its ``error``
    (NaN where there is none), the ``verdict`` (one of :data:`VERDICTS`) and the ``members`` it read."""

    verdict: str
    value: str
    number: float = float("nan")
    error: float = float("nan")
    members: int = 0


@dataclass(frozen=True)
class Claim:
    """A row of the paper's table: ``key``, the ``claim`` and the ``paper``'s value, the presets that measure it
    (``small``, ``full``), the ``test`` (the band that counts as agreement, in words), the ``figure`` panel of
    torchfrac.output.figures that shows it, the ``tolerance`` of its key number between numerics variants,
    ``measure`` (the members of those presets' runs -> Measurement) and ``needs``: what the small presets lack
    to show it and the runs that would (from the regimes measured in docs/presets.md), printed where the small
    runs' verdict is ``not shown``."""

    key: str
    claim: str
    paper: str
    small: tuple[str, ...]
    full: tuple[str, ...]
    test: str
    figure: str
    tolerance: float
    measure: Callable[[list[Member]], Measurement]
    needs: str = ""


def claim_members(runs: Runs, presets: Sequence[str]) -> list[Member]:
    """The members of the runs of ``presets`` (each dataset analysed where it lacks the regime variables)."""
    named = {f"{p}[{i}]": ds for p in presets for i, ds in enumerate(runs.get(p, ()))}
    return members(named) if named else []


def measure(claim: Claim, runs: Runs, small: bool = True) -> Measurement:
    """The claim measured on the runs of its small (or full) presets; ``not run`` where there are none. A claim
    without presets (a number computed from the load) is measured on no members."""
    presets = claim.small if small else claim.full
    if not presets:
        return claim.measure([])
    ms = claim_members(runs, presets)
    if not ms:
        return Measurement("not run", "no run of " + ", ".join(presets))
    return claim.measure(ms)


def moved(claim: Claim, base: Measurement, other: Measurement) -> bool | None:
    """Whether the answer changes from ``base`` to ``other`` (a numerics variant): another verdict, or key numbers
    further apart than the claim's tolerance plus both uncertainties. None where either was not run."""
    if "not run" in (base.verdict, other.verdict):
        return None
    if base.verdict != other.verdict:
        return True
    if not (math.isfinite(base.number) and math.isfinite(other.number)):
        return False
    err = sum(e for e in (base.error, other.error) if math.isfinite(e))
    return abs(base.number - other.number) > claim.tolerance + err


def _regimes(ms: Sequence[Member]) -> str:
    """'straight 3, tip_split 1': the members' regimes counted."""
    words = [m.regime for m in ms]
    return ", ".join(f"{w} {words.count(w)}" for w in dict.fromkeys(words))


def _seed_text(m: Member, ms: Sequence[Member]) -> str:
    """What tells ``m`` apart from the others of ``ms`` at its load: ' H = 212' where they differ in H (the strip
    width, xi), ' seed 1' where in the noise seed (an ensemble), else ''."""
    same = [o for o in ms if o.G0 == m.G0 and o is not m]
    same_h = [o for o in same if not (math.isfinite(o.H) and math.isfinite(m.H)) or o.H == m.H]
    text = f" H = {m.H:.4g}" if len(same_h) < len(same) else ""
    return text + (f" seed {int(m.value('seed'))}" if same_h and math.isfinite(m.value("seed")) else "")


def _finite(ms: Sequence[Member], name: str) -> list[Member]:
    return [m for m in ms if math.isfinite(m.value(name))]


def _mean_spread(values: Sequence[float], errors: Sequence[float]) -> tuple[float, float]:
    """Mean and uncertainty: the spread between the values (standard deviation) or, for one value, its error."""
    v = np.asarray(values, dtype=np.float64)
    if v.size > 1:
        return float(v.mean()), float(v.std(ddof=1))
    e = float(errors[0]) if errors else float("nan")
    return float(v[0]), e


def _straight_speeds(ms: Sequence[Member]) -> str:
    """The speeds where the regimes were decided (regime_v), as a range in c_s."""
    v = [m.value("regime_v") for m in ms if math.isfinite(m.value("regime_v"))]
    return f"regime_v {min(v):.3f}-{max(v):.3f} c_s" if v else "no speed"


def measure_gamma(ms: list[Member], v_at: float = 0.92) -> Measurement:
    """Gamma(v) of centred cracks at several loads (torchfrac.analysis.fracture_energy, per dataset): Gamma(v_at)
    and the largest relative spread between the loads' curves over 0.5 <= v <= v_at + 0.03 c_s."""
    datasets = {id(m.ds): m.ds for m in ms if m.centred}
    best: tuple[float, float, float, int] | None = None
    for ds in datasets.values():
        if len(np.unique(ds["G0_over_Gamma0"].values)) < 2 or "G" not in ds:
            continue
        fe = fracture_energy(ds, v_at=v_at)
        at = float(fe["Gamma_vc_over_Gamma0"])
        v = fe["v"].values
        both = (fe["n_members"].values >= 2) & (v >= 0.5) & (v <= v_at + 0.03)
        if not both.any():
            continue
        spread = float(np.nanmax((fe["Gamma_max"].values - fe["Gamma_min"].values)[both] / fe["Gamma"].values[both]))
        err = float(np.interp(v_at, v[np.isfinite(fe["Gamma_std"].values)],
                              fe["Gamma_std"].values[np.isfinite(fe["Gamma_std"].values)]))
        best = (at, err, spread, ds.sizes["member"])
        break
    if best is None:
        return Measurement("not shown", "no batch of centred cracks at >= 2 loads with G and speeds >= 0.5 c_s",
                           members=len(ms))
    at, err, spread, n = best
    if not math.isfinite(at):
        return Measurement("not shown", f"the binned Gamma(v) of {n} loads does not reach {v_at} c_s (largest "
                           f"spread between the loads' curves {spread:.0%} of Gamma above 0.5 c_s)", members=n)
    ok = abs(at - 1.2) <= 0.12 and spread <= 0.1
    return Measurement("agrees" if ok else "disagrees",
                       f"Gamma({v_at} c_s) = {at:.2f} +- {err:.2f} Gamma_0 over {n} loads; largest spread between "
                       f"the loads' curves {spread:.0%} of Gamma at 0.5-{v_at + 0.03:.2f} c_s", at, err, n)


def measure_vc(ms: list[Member], ell0: float, test: Callable[[float, float], bool]) -> Measurement:
    """v_c of the members at ell0/xi = ``ell0`` whose path has an oscillation onset: their mean and spread, and
    whether it depends on the load; ``test(mean, uncertainty)`` gives the verdict."""
    sel = [m for m in ms if not m.centred and math.isclose(m.ell0, ell0, rel_tol=1e-6)]
    if not sel:
        return Measurement("not shown", f"no strip member at ell0/xi = {ell0:g}", members=len(ms))
    osc = _finite(sel, "v_c")
    if not osc:
        return Measurement("not shown", f"no onset in {len(sel)} member(s) ({_regimes(sel)}; "
                           f"{_straight_speeds(sel)})", members=len(sel))
    vc, err = _mean_spread([m.value("v_c") for m in osc], [m.value("v_c_err") for m in osc])
    loads = ", ".join(f"{m.G0:g}{_seed_text(m, osc)}: {m.value('v_c'):.3f}" for m in osc)
    return Measurement("agrees" if test(vc, err) else "disagrees",
                       f"v_c = {vc:.3f} +- {err:.3f} c_s from {len(osc)} onset(s) (G0/Gamma0 {loads}); "
                       f"{_regimes(sel)}", vc, err, len(sel))


def measure_amplitude_ratio(ms: list[Member]) -> Measurement:
    """lambda_sat / A_sat of the members with a saturated oscillation (paper: about 10)."""
    osc = [m for m in _finite(ms, "amplitude_sat") if math.isfinite(m.value("wavelength_sat"))
           and m.value("amplitude_sat") > 0]
    if not osc:
        return Measurement("not shown", f"no saturated oscillation ({_regimes(ms)})", members=len(ms))
    ratios = [m.value("wavelength_sat") / m.value("amplitude_sat") for m in osc]
    errs = [r * math.hypot(m.value("wavelength_sat_std") / m.value("wavelength_sat"),
                           m.value("amplitude_sat_std") / m.value("amplitude_sat")) for r, m in zip(ratios, osc)]
    r, err = _mean_spread(ratios, errs)
    parts = "; ".join(f"A = {m.value('amplitude_sat'):.2f} +- {m.value('amplitude_sat_std'):.2f} xi, lambda = "
                      f"{m.value('wavelength_sat'):.1f} +- {m.value('wavelength_sat_std'):.1f} xi" for m in osc)
    return Measurement("agrees" if 5.0 <= r <= 20.0 else "disagrees", f"lambda/A = {r:.1f} +- {err:.1f} ({parts})",
                       r, err, len(ms))


def measure_lambda_gamma(ms: list[Member]) -> Measurement:
    """Fig. 4a's line: lambda_sat against Gamma(v_c)/mu over oscillating members at >= 3 ell0/xi; the intercept
    (xi) is the key number, finite (positive beyond its fit error) for agreement."""
    try:
        pts = wavelength_points({m.source: m.ds for m in ms})
    except MissingData as e:
        return Measurement("not shown", f"{e} ({_regimes(ms)})", members=len(ms))
    if len(pts.gamma_over_mu) < 3:
        return Measurement("not shown", f"{len(pts.gamma_over_mu)} oscillating ell0/xi: a line needs >= 3",
                           members=len(ms))
    slope, intercept = linear_fit(pts.gamma_over_mu, pts.wavelength)
    fit = np.polyfit(pts.gamma_over_mu, pts.wavelength, 1, cov=True)[1]
    err = float(math.sqrt(fit[1, 1]))
    return Measurement("agrees" if slope > 0 and intercept > err else "disagrees",
                       f"lambda = {slope:.2f} Gamma/mu + ({intercept:.1f} +- {err:.1f}) xi over "
                       f"{len(pts.gamma_over_mu)} members", intercept, err, len(ms))


def measure_lambda_H(ms: list[Member]) -> Measurement:
    """lambda_sat against H: the relative spread between the widths' wavelengths, agreement below 10 % plus the
    longest and shortest wavelengths' own spreads (their cycle-to-cycle std, in quadrature); where those exceed
    10 % the runs cannot test the claim (*not shown*)."""
    osc = _finite([m for m in ms if not m.centred], "wavelength_sat")
    widths = sorted({round(m.H, 3) for m in osc})
    if len(widths) < 2:
        where = f"only at H = {widths[0]:g} xi" if widths else "at none"
        every = ", ".join(f"{h:g}" for h in sorted({round(m.H, 2) for m in ms}))
        return Measurement("not shown", f"a crack oscillates {where} of H = {every} xi; lambda against H needs two "
                           f"or more ({_regimes(ms)}, {_straight_speeds(ms)})", members=len(ms))
    lam = np.array([m.value("wavelength_sat") for m in osc])
    std = np.array([m.value("wavelength_sat_std") for m in osc])
    spread = float((lam.max() - lam.min()) / lam.mean())
    resolution = float(np.hypot(std[lam.argmax()], std[lam.argmin()]) / lam.mean())
    text = ", ".join(f"H = {m.H:.4g}: {m.value('wavelength_sat'):.1f} +- {m.value('wavelength_sat_std'):.1f} xi"
                     for m in osc)
    if not resolution <= 0.1:
        why = (f"the wavelengths' own spreads ({resolution:.0%} together) exceed" if math.isfinite(resolution)
               else "the wavelengths' own spreads are not recorded, so they may exceed")
        return Measurement("not shown", f"lambda_sat spread {spread:.0%}, but {why} the 10 % the claim is tested at "
                           f"({text})", spread, resolution, len(ms))
    return Measurement("agrees" if spread <= 0.1 + resolution else "disagrees",
                       f"lambda_sat spread {spread:.0%} +- {resolution:.0%} ({text})", spread, resolution, len(ms))


def split_speed(m: Member) -> float:
    """The speed (c_s) at which a member tip-split: the solver's ``split_v``, else the analysis' ``regime_v``
    (both the mean of v over the 5 samples up to the split); NaN for a member that did not split."""
    if m.regime != "tip_split":
        return float("nan")
    v = m.value("split_v")
    return v if math.isfinite(v) else m.value("regime_v")


def measure_splits(ms: list[Member], lo: float, hi: float, label: str) -> Measurement:
    """Tip-splitting controls: every member should split at a speed in [lo, hi] c_s and none oscillate; the
    key number is the mean split speed."""
    split = [m for m in ms if math.isfinite(split_speed(m))]
    oscillating = [m for m in ms if m.regime == "oscillating" or m.value("oscillated_before_split") > 0]
    if not split:
        return Measurement("not shown", f"no member tip-splits ({_regimes(ms)}, {_straight_speeds(ms)})",
                           members=len(ms))
    v = [split_speed(m) for m in split]
    inside = [lo <= x <= hi for x in v]
    text = ", ".join(f"G0/Gamma0 {m.G0:g}: {split_speed(m):.3f}" for m in split)
    verdict = "agrees" if all(inside) and len(split) == len(ms) and not oscillating else \
        "disagrees" if not any(inside) else "partly"
    mean, err = _mean_spread(v, [float("nan")])
    extra = f"; {len(oscillating)} oscillated" if oscillating else "; none oscillated"
    return Measurement(verdict, f"{label}: split_v {text} c_s ({sum(inside)} of {len(ms)} in {lo}-{hi}){extra}; "
                       f"{_regimes(ms)}", mean, err, len(ms))


def _vc_029(vc: float, err: float) -> bool:
    return abs(vc - 0.92) <= 0.02 + (err if math.isfinite(err) else 0.0)


def _vc_145(vc: float, err: float) -> bool:
    return vc - (err if math.isfinite(err) else 0.0) > RAYLEIGH


def paper_claims() -> list[Claim]:
    """The rows of issue 16 that runs measure (the background strain, computed from the load, is the script's)."""
    return [
        Claim("gamma_v", "Gamma(v) from accelerating centred cracks, loads 2, 3, 4, 6, on one curve",
              "collapse; Gamma(v_c)/Gamma_0 ~ 1.2", ("figS4_small",), ("figS4",),
              "Gamma(0.92) within 10 % of 1.2 Gamma_0 and the loads' curves within 10 %", "figS4", 0.05,
              measure_gamma),
        Claim("vc_029", "v_c for ell0/xi = 0.29, independent of load", "~ 0.92 c_s",
              ("fig3a_small", "fig2_small_fine"), ("fig3a", "fig2", "figS2"), "|v_c - 0.92| <= 0.02 c_s + its spread",
              "fig3", 0.01, lambda ms: measure_vc(ms, 0.29, _vc_029),
              "oscillating cracks at several loads. On Delta = 0.21 xi no small preset oscillated (H <= 80 xi, "
              "G0/Gamma0 1.4-2.6: straight, or tip_split at 2.6); on Delta = 0.15 xi strips of H = 20-40 xi "
              "oscillate at G0/Gamma0 = 2.2 only (fig2_small_fine, phase_diagram_small_fine: v_c 0.96-0.99 c_s), "
              "so the load-independence needs the paper's H = 300 xi (fig3a)"),
        Claim("vc_145", "v_c for ell0/xi = 1.45", f"a few % higher, above c_R = {RAYLEIGH} c_s",
              ("fig3b_small",), ("fig3b",), f"v_c minus its spread above {RAYLEIGH} c_s", "fig3", 0.01,
              lambda ms: measure_vc(ms, 1.45, _vc_145),
              "an oscillating crack at ell0/xi = 1.45: no small preset oscillated there (fig3b_small, "
              "H = 60 xi: straight at G0/Gamma0 1.4-2.6; phase_diagram_small, H = 20-40 xi: straight or tip_split "
              "up to 3.5); the paper's H = 300 xi (fig3b)"),
        Claim("a_lambda", "saturated amplitude against wavelength", "A about 10 x smaller than lambda",
              ("fig2_small_fine",), ("fig2", "fig3a", "figS2"), "lambda_sat / A_sat between 5 and 20", "fig2d", 2.0,
              measure_amplitude_ratio),
        Claim("lambda_gamma", "lambda against Gamma(v_c)/mu", "linear with finite intercept",
              ("fig4a_small",), ("fig4a",), "slope > 0, intercept above its fit error (>= 3 members)", "fig4a", 2.0,
              measure_lambda_gamma,
              "oscillations at several ell0/xi with lambda set by Gamma/mu: fig4a_small (Delta = 0.21 xi, "
              "H = 60 xi) runs straight at all five, and so it does on Delta = 0.15 xi (its fine check, H = 60.15 xi, "
              "0.930-0.970 c_s); fig4a_small_fine (Delta = 0.15 xi, H = 40 xi, about an hour) "
              "oscillates at ell0/xi = 0.15 and 0.29 with lambda 13.5 and 15.7 xi, set by the strip rather than by "
              "Gamma/mu, and runs straight at 0.58; the paper's H = 300 xi (fig4a)"),
        Claim("lambda_H", "lambda independent of H (fourfold change)", "negligible variation",
              ("figS2_small",), ("figS2",), "lambda_sat within 10 % across H, plus their spreads (below 10 %)",
              "figS2", 0.05, measure_lambda_H,
              "oscillations at H a factor 4 apart: figS2_small (H = 40-80 xi at G0/Gamma0 = 1.8, Delta = 0.21 xi) "
              "runs straight, and so it does on Delta = 0.15 xi (its fine check: 0.939-0.946 c_s); the "
              "oscillating small strips (Delta = 0.15 xi, G0/Gamma0 = 2.2) give lambda = 16.8 +- 5.2 xi at H = 20.1 "
              "and 15.5 +- 0.9 xi at H = 40 (a twofold change, the same within the spread); the "
              "fourfold change at the paper's load needs figS2 (H/ell0 = 365-1460)"),
        Claim("lefm", "linear-elastic control", "straight, tip-splits above ~ 0.9 c_s, no oscillation",
              ("lefm_control_small",), ("lefm_control",), "every member splits at 0.85-0.95 c_s, none oscillates",
              "fig3", 0.02, lambda ms: measure_splits(ms, 0.85, 0.95, "linear elasticity")),
        Claim("f_one", "f = 1 model", "tip-splitting at 0.40-0.55 c_s", ("f_one_small",), ("f_one",),
              "every member splits at 0.40-0.55 c_s, none oscillates", "fig3", 0.02,
              lambda ms: measure_splits(ms, 0.40, 0.55, "f = 1")),
    ]


def _num(x: float, fmt: str = ".3g") -> str:
    return format(x, fmt) if math.isfinite(x) else "-"


def speed_at(m: Member, d: float, half_width: float) -> float:
    """The member's mean crack speed v (c_s) over the samples whose crack length is within ``half_width`` (xi)
    of ``d`` (xi); NaN where none is."""
    dd, v = m.series("d"), m.series("v")
    near = np.isfinite(v) & (np.abs(dd - d) <= half_width)
    return float(np.mean(v[near])) if near.any() else float("nan")


ONSET_SPAN = 100.0
"""tau before a member's oscillation onset over which :func:`run_summary` reads what the crack takes there."""


def onset_gamma(ds: xr.Dataset, m: Member) -> tuple[float, float]:
    """Gamma(v_c) of a member with an onset two ways (Gamma_0): the J-integral's G at the onset (Fig. 4a's,
    :func:`torchfrac.output.figures.onset_G`) and what the crack takes per unit advance (band and dissipation,
    :func:`torchfrac.analysis.crack_budget`) over the :data:`ONSET_SPAN` tau before it; NaN without an onset.
    At H = 300 xi the fields about the tip still grow, and J counts their growth inside its contour as well
    (docs/notes/energy-budget-full-size.md)."""
    i = onset_index(m)
    if i is None:
        return math.nan, math.nan
    t_on = float(m.time[i])
    take = float(crack_budget(ds, between=(t_on - ONSET_SPAN, t_on))["taken"].values[m.index])
    return onset_G(m), take


def run_summary(ds: xr.Dataset) -> list[str]:
    """One line per member of a (full-size) run: its regime, v(d) at d = H/2, H, 2H, 4H, ... up to the
    crack length reached, the oscillation's onset_d, v_c (with Gamma(v_c) two ways, :func:`onset_gamma`), A_sat
    and lambda_sat, what the crack takes per unit advance (band and dissipation; Gamma(v_ss) where its speed and
    fields are steady: :func:`torchfrac.analysis.steady_fracture_energy`), with its J-integral G, and the
    largest |energy_error| (issue 43's list), and in a treadmill the band's surface energy per unit length early
    and at most, and when it rose (torchfrac.analysis.wake.widening: the band widening a second time, side
    branches), and the path's own wiggle early, where it rose tenfold and at the end
    (torchfrac.analysis.kink.own_wiggle_history). Units: xi, c_s, Gamma_0."""
    ms = members({"run": ds})
    ss = steady_fracture_energy(ds) if "v" in ds and "G0_over_Gamma0" in ds else None
    wide = widening(ds) if "surface_energy" in ds and ds.attrs.get("geometry") == "treadmill" else None
    H = float(ds.attrs.get("H", float("nan")))
    lines = []
    for m in ms:
        dd = m.series("d")
        d_max = float(np.nanmax(dd)) if np.isfinite(dd).any() else 0.0
        marks, k = [], 0.5
        while math.isfinite(H) and k * H <= d_max:
            marks.append(k * H)
            k *= 2
        vd = ", ".join(f"{_num(speed_at(m, d, 0.05 * H))} at {d:.0f}" for d in marks) or "-"
        if ss is not None:
            vss, steady, G = (float(ss[k].values[m.index]) for k in ("v_ss", "steady", "G_mean"))
            speed_steady, taken, band_kept, dissipation, F, ends = (
                float(ss[k].values[m.index]) for k in ("speed_steady", "taken", "band", "dissipation", "field_growth",
                                                       "ends"))
            parts = f"(band {_num(band_kept)}, dissipation {_num(dissipation)}) of G0 = {m.G0:g}"
            take = f"the crack takes {_num(taken)} Gamma_0 per unit advance {parts}"
            if steady:
                gamma = (f"steady at v_ss {_num(vss)} c_s: Gamma(v_ss) = {_num(taken)} Gamma_0, what the crack takes "
                         f"per unit advance {parts}, {_num(ends)} leaving through the window's ends")
            elif speed_steady:
                gamma = (f"speed steady at {_num(vss)} c_s but not its fields (the window's T + U grows by "
                         f"{_num(F)} Gamma_0 per unit advance): {take}")
            else:
                gamma = f"not steady (mean v {_num(vss)} c_s over the last 30 %); {take}"
            gamma += f", J-integral G {_num(G)} Gamma_0"
        else:
            gamma = "Gamma(v): no speed series"
        err = m.series("energy_error")
        worst = float(np.nanmax(np.abs(err))) if np.isfinite(err).any() else float("nan")
        drift = energy_drift(m.series("total_energy"), m.series("ramp_work"), m.series("treadmill_energy"), dd,
                             m.G0) if {"total_energy", "ramp_work", "treadmill_energy"} <= set(ds) else float("nan")
        label = f"G0/Gamma0 {m.G0:g}, ell0/xi {m.ell0:g}"
        band = ""
        if wide is not None:
            early, top, when, where = (float(wide[k].values[m.index]) for k in
                                       ("band_early", "band_max", "widening_time", "widening_d"))
            band = "" if not math.isfinite(early) else (
                f"; band {_num(early)} -> max {_num(top)} Gamma_0 per unit length, "
                + (f"widening (+{wide.attrs['rise']:g}) from t = {when:.0f} tau (d = {where:.0f} xi)"
                   if math.isfinite(when) else "no widening"))
        hist = own_wiggle_history(dd, m.series("tip_y")) if "tip_y" in ds else None
        wiggle = "" if hist is None or not math.isfinite(hist["early"]) else (
            f"; its own wiggle (the largest |tip_y - line| per {KINK_WINDOW:g} xi of crack) {hist['early']:.2g} xi "
            "early, " + (f"{RISE:g}x that from d = {hist['rise_d']:.0f} xi" if math.isfinite(hist["rise_d"])
                         else f"never {RISE:g}x that") + f", {hist['last']:.2g} xi in its last window")
        J_on, take_on = onset_gamma(ds, m)
        at_onset = (f" (Gamma(v_c): J-integral G {_num(J_on)} Gamma_0 at the onset, the crack takes {_num(take_on)} "
                    f"over the {ONSET_SPAN:g} tau before it)" if math.isfinite(J_on) or math.isfinite(take_on) else "")
        lines.append(
            f"{label}: {m.regime}; v(d) = {vd} (c_s at d in xi); onset_d {_num(m.value('onset_d'))} xi, "
            f"v_c {_num(m.value('v_c'))} c_s{at_onset}, A_sat {_num(m.value('amplitude_sat'))} xi, lambda_sat "
            f"{_num(m.value('wavelength_sat'))} xi; {gamma}{band}{wiggle}; max |energy_error| {_num(100 * worst, '.2g')} %"
            + (f" (the identity drifts {_num(100 * drift, '.2g')} % of G0 per unit crack advance)"
               if math.isfinite(drift) else ""))
    return lines


PATHS_PART = 0.1
"""|tip_y - tip_y of the base run| (xi) past which :func:`against_base` says two runs' paths have parted."""


def _time_at(t: np.ndarray, d: np.ndarray, d_at: float) -> float:
    """The first time (tau) the crack length ``d`` reaches ``d_at`` (xi); NaN where it never does."""
    past = np.flatnonzero(np.isfinite(d) & (d >= d_at))
    return float(t[past[0]]) if math.isfinite(d_at) and past.size else float("nan")


def event_time(m: Member) -> float:
    """The first event of a member's path (tau): its oscillation's onset (the time its crack reached onset_d)
    or its tip's split (``split_time``), whichever came first; NaN for a path with neither."""
    onset = _time_at(m.time, m.series("d"), m.value("onset_d"))
    split = m.value("split_time") if m.regime == "tip_split" else float("nan")
    times = [t for t in (onset, split) if math.isfinite(t)]
    return min(times) if times else float("nan")


def against_base(ds: xr.Dataset, base: xr.Dataset, part: float = PATHS_PART, start: float = 0.0) -> list[str]:
    """One line per member of a numerics check's run ``ds`` against its base run ``base``, over the times both
    reached (a partial check compares with the base run's same span, not with its end) from ``start`` tau (a
    check that started from the base run's checkpoint there carries the base's series before it): how far the
    tip's paths and crack lengths differ and when the paths part (by ``part`` xi), when the band widens (both
    measured on the common span), the regimes and when each tip split, and the oscillation's onset and
    numbers of each. Units: xi, tau, c_s."""
    end = float(min(ds["time"].values[-1], base["time"].values[-1]))
    ds, base = analyse_until(ds, end), analyse_until(base, end)
    t, tb = ds["time"].values, base["time"].values
    own = t >= start - 1e-9
    wide = ((widening(ds), widening(base)) if "surface_energy" in ds and ds.attrs.get("geometry") == "treadmill"
            else None)
    lines = []
    for m, mb in zip(members({"run": ds}), members({"run": base}), strict=False):
        yb, db = (np.interp(t, tb, mb.series(k)) for k in ("tip_y", "d"))
        dy, dd = (np.abs(m.series("tip_y") - yb)[own], np.abs(m.series("d") - db)[own])
        parted = np.flatnonzero(dy > part)
        before = slice(None, parted[0] if parted.size else None)
        span = (f"t = {start:.0f}-{end:.0f} tau, from the base run's t = {start:.0f} tau checkpoint" if start > 0
                else f"t = 0-{end:.0f} tau")
        if not dy[before].size:
            text = f"against the base run over {span}: the paths more than {part:g} xi apart from its start"
        else:
            text = (f"against the base run over {span}: tip_y within {_num(float(np.nanmax(dy[before])), '.2g')}"
                    f" xi and d within {_num(float(np.nanmax(dd[before])), '.2g')} xi"
                    + (f" until the paths part (by {part:g} xi) at t = {t[own][parted[0]]:.0f} tau" if parted.size
                       else f", the paths never part by {part:g} xi"))
        if wide is not None:
            when = [float(w["widening_time"].values[m.index]) for w in wide]
            text += (f"; band widening from t = {_num(when[0], '.0f')} tau (base {_num(when[1], '.0f')})"
                     if np.isfinite(when).any() else "; no band widening in either")
        text += f"; {m.regime} (base {mb.regime})"
        split = [x.value("split_time") if x.regime == "tip_split" and x.value("split_time") <= end + 1e-9
                 else math.nan for x in (m, mb)]
        if np.isfinite(split).any():
            text += f", split at t = {_num(split[0], '.0f')} tau (base {_num(split[1], '.0f')})"
        onset = [(x.value("onset_d"), _time_at(x.time, x.series("d"), x.value("onset_d"))) for x in (m, mb)]
        base_onset = f"base {_num(onset[1][0], '.0f')} xi at t = {_num(onset[1][1], '.0f')} tau"
        text += (f"; onset_d {_num(onset[0][0], '.0f')} xi at t = {_num(onset[0][1], '.0f')} tau ({base_onset})"
                 if math.isfinite(onset[0][0]) else f"; no onset ({base_onset})" if math.isfinite(onset[1][0])
                 else "; no onset in either")
        if math.isfinite(onset[0][0]) and math.isfinite(onset[1][0]):
            text += "".join(f"; {name} {_num(m.value(key))} (base {_num(mb.value(key))}) {unit}" for name, key, unit in
                            (("v_c", "v_c", "c_s"), ("A_sat", "amplitude_sat", "xi"),
                             ("lambda_sat", "wavelength_sat", "xi")))
        lines.append(f"G0/Gamma0 {m.G0:g}, ell0/xi {m.ell0:g}: {text}")
    return lines


def energy_drift(total: np.ndarray, ramp_work: np.ndarray, treadmill_energy: np.ndarray, d: np.ndarray,
                 G0: float) -> float:
    """The energy identity's change from the first sample to the last finite one per unit crack advance, as a
    fraction of the energy G0 flowing to the tip per unit advance: a run-length-free measure of the scheme's
    energy error (energy_error is relative to the window's initial energy, so it grows with the run). NaN where
    the crack did not advance."""
    E = energy_balance(total, ramp_work, treadmill_energy)
    ok = np.flatnonzero(np.isfinite(E) & np.isfinite(d))
    if ok.size < 2 or not d[ok[-1]] - d[ok[0]] > 0 or not G0 > 0:
        return float("nan")
    return float((E[ok[-1]] - E[ok[0]]) / (d[ok[-1]] - d[ok[0]]) / (G0 * GAMMA0_OVER_ECXI))
