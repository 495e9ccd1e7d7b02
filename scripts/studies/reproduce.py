"""Reproduce Chen, Bouchbinder & Karma 2017: run the presets, measure each claim, write docs/reproduction.md.

    python scripts/studies/reproduce.py --small                      # run what is missing, then write the document
    python scripts/studies/reproduce.py --small --dry-run            # list the runs and their commands, run nothing
    python scripts/studies/reproduce.py --report                     # the document from the runs already there
    python scripts/studies/reproduce.py --small --claims f_one lefm --checks dt4 --deadline 50
    python scripts/studies/reproduce.py --campaign --background --deadline 170   # the full-size campaign (issue 43)

The claims and their tests are torchfrac.output.reproduction's (``paper_claims``) plus the background strain,
computed here from the paper's loads (``torchfrac.geometry.background_strain``). Every job of every preset a
selected claim reads (a sweep's jobs one by one; ``--small``: the 2-core presets, else the paper's) runs under each
selected numerics variant (``reproduction.VARIANTS``: base; dt4 = dt/4 and time.phi_keep=0; fine = the next finer
grid, Delta 0.21 -> 0.15 -> 0.105 xi, dt <= Delta/60 tau/xi, phi_keep=0; jmin = material.J_min=0.1; seeds =
noise.seed=[0,1,2] as one batch, only for the presets whose crack oscillates, ``reproduction.ENSEMBLE_PRESETS``;
dt2 = dt/2 and phi_keep=0, w150 = the window W = 150 xi, both only when named) as

    python -m torchfrac experiment=PRESET [job overrides] [variant overrides] hydra.run.dir=RUNS/PRESET/VARIANT/JOB

one after another, the base runs first and each group cheapest first (members x nodes x steps). ``--campaign``
runs instead the full-size campaign's jobs (:data:`CAMPAIGN`, issue 43's order: figS2 at H = 106 xi, fig3a's
G0/Gamma0 = 2.6 member alone, figS2 at H = 212 xi, fig4a's ell0/xi = 0.15 member, the dt/2 and W = 150 xi checks
of the first, fig4a's ell0/xi = 2.9 member, fig4a's other members one by one, the checks of the two tip-splits
from their base runs' checkpoints (a job's ``start``), the first's finer-grid check, ...),
in that order.

Running the jobs, resuming them over stops and archiving their series: scripts/studies/campaign.py.

The document: a summary table (claim, paper; for the small presets and for the full-size ones: measured,
verdict, whether the answer moves under each numerics check; "(to T of T_end tau)" where a run is partial), then
per claim the test, each run's command, grid (H, W, Delta, dt), wall time and machine, the measured value under
every variant, a full-size run's per-member summary (regime, v(d), onset, v_c, A_sat, lambda_sat, Gamma(v),
largest energy error), a figure (torchfrac.output.figures' panel, PNG beside the document) and the full-size
presets' node-steps and their cost at the cell-update rate the small runs measured here.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import subprocess
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

import yaml
from campaign import (  # the sibling script (its folder is on sys.path when run)
    ARCHIVE_EVERY,
    KINK_VARIANTS,
    ROOT,
    RUNS_ENV,
    Job,
    Stop,
    archive_job,
    campaign_jobs,
    command,
    completed,
    config_work,
    default_runs,
    hours_left,
    is_complete,
    job_t_end,
    live,
    lock_runs,
    machine,
    overrides,
    reach_text,
    reaches,
    record,
    restart_text,
    run_jobs,
    shown,
    slot_rate,
    twins,
    wall_text,
)

from torchfrac import __version__
from torchfrac.analysis import analyse_until
from torchfrac.analysis.kink import BACK, WINDOW, kick_response
from torchfrac.config import compose, sweep_jobs
from torchfrac.geometry import background_strain
from torchfrac.output.collect import open_run
from torchfrac.output.figures import DPI, FIGURES, MissingData, members, prepare
from torchfrac.output.reproduction import (
    VARIANTS,
    Claim,
    Measurement,
    against_base,
    measure,
    moved,
    paper_claims,
    run_summary,
)

STRAIN_LOADS = (("fig3a", 2.6, 3.62), ("fig3b", 3.0, 8.90))
"""(preset, G0/Gamma0, the paper's eps_yy in %) of the background-strain row."""


def strain_claim() -> Claim:
    """eps_yy of the intact strip at the paper's two loads, from the full presets' H, ell0/xi and elasticity."""

    def measure_strain(_members) -> Measurement:
        parts, worst = [], 0.0
        for preset, G0, paper in STRAIN_LOADS:
            cfg = compose([f"experiment={preset}", f"load.G0_over_Gamma0={G0}"])
            ell0 = float(cfg.material.ell0_over_xi)
            eps = 100 * background_strain(G0, ell0, float(cfg.geometry.H), str(cfg.material.elasticity),
                                          float(cfg.material.J_min))
            worst = max(worst, abs(eps - paper) / paper)
            parts.append(f"{eps:.3f} % at G0/Gamma0 = {G0:g}, ell0/xi = {ell0:g}, H = {cfg.geometry.H:g} xi")
        return Measurement("agrees" if worst <= 0.01 else "disagrees", "; ".join(parts), worst, float("nan"))

    return Claim("strain", "background strain for G0/Gamma0 = 2.6 (ell0/xi 0.29) and 3.0 (1.45)", "3.62 %, 8.90 %",
                 (), (), "both within 1 % (relative) of the paper's", "", 0.0, measure_strain)


def open_runs(jobs: Sequence[Job], archive: Path, variant: str) -> dict[str, list]:
    """The archived runs of ``variant`` by preset."""
    out: dict[str, list] = {}
    for job in jobs:
        rec = record(job, archive)
        if job.variant == variant and rec is not None:
            out.setdefault(job.preset, []).append(open_run(rec[0]))
    return out


def grid_text(ds) -> str:
    a = ds.attrs
    return (f"H = {float(a['H']):.5g}, W = {float(a['W']):.5g} xi, Delta = {float(a['dx']):g} xi, "
            f"dt = {float(a['dt']):g} tau, {ds.sizes['member']} member(s) of {int(a['nx']) * int(a['ny']) / 1e3:.0f}k "
            f"nodes")


def cell_rate(jobs: Sequence[Job], archive: Path) -> float:
    """Cell-updates/s of the complete archived runs (median): members x nodes x steps / wall."""
    rates = []
    for job in jobs:
        rec = record(job, archive)
        if rec is not None and rec[1].get("wall_s") and is_complete(rec[1]):
            with open_run(rec[0], load=False) as ds:
                a = ds.attrs
                rates.append(ds.sizes["member"] * int(a["nx"]) * int(a["ny"]) * int(a["steps"])
                             / float(rec[1]["wall_s"]))
    return float(sorted(rates)[len(rates) // 2]) if rates else float("nan")


def run_rate(ds, info: dict, start: float | None = None) -> float:
    """Cell-updates/s of one archived run, complete or partial: members x nodes x ((t - start) / dt) / wall, with
    ``start`` (tau) where a check or study began from its base run's checkpoint (:attr:`Job.start`: the series
    before it, and its steps, are the base run's; the wall time is the job's own)."""
    wall = float(info.get("wall_s") or "nan")
    t = float(ds["time"].values[-1]) if ds.sizes.get("time") else float("nan")
    a = ds.attrs
    return ds.sizes["member"] * int(a["nx"]) * int(a["ny"]) * (t - (start or 0.0)) / float(a["dt"]) / wall


def full_cost(preset: str, rate: float) -> str:
    """Node-steps of a full-size preset (every job of its sweep) and their cost at ``rate`` cell-updates/s."""
    total, parts = 0.0, []
    for job in sweep_jobs(preset):
        n, nodes, steps = config_work([f"experiment={preset}", *job])
        total += n * nodes * steps
        parts.append(f"{n} x {nodes / 1e6:.1f}M nodes x {steps:.2g} steps")
    hours = total / rate / 3600 if math.isfinite(rate) else float("nan")
    return f"`{preset}`: {' + '.join(parts)} = {total:.2g} cell-updates, {hours:.0f} h at this CPU's rate"


def figure_for(claim: Claim, runs: dict[str, list], out: Path, suffix: str = "") -> Path | None:
    """The claim's panel drawn from its base runs as ``out/<claim><suffix>.png``; None where the data cannot
    give it."""
    datasets = {f"{p}[{i}]": ds for p in claim.small + claim.full for i, ds in enumerate(runs.get(p, ()))}
    if not claim.figure or not datasets:
        return None
    try:
        fig = FIGURES[claim.figure](prepare(datasets))
    except MissingData:
        return None
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"{claim.key}{suffix}.png"
    fig.savefig(path, dpi=DPI)
    return path


@dataclass(frozen=True)
class Side:
    """One column group of the document: the small presets' runs (``small``) or the full-size ones, their
    ``jobs`` and numerics ``variants`` (base first)."""

    small: bool
    jobs: tuple[Job, ...]
    variants: tuple[str, ...]

    @property
    def checks(self) -> list[str]:
        return [v for v in self.variants if v != "base"]

    def presets(self, claim: Claim) -> tuple[str, ...]:
        return claim.small if self.small else claim.full

    def applies(self, claim: Claim, variant: str) -> bool:
        """Whether the check ``variant`` is run for any of the claim's presets on this side (a claim computed
        from the load has none)."""
        return any(VARIANTS[variant].applies(p) and any(j.preset == p and j.variant == variant for j in self.jobs)
                   for p in self.presets(claim))

    def share(self, claim: Claim, variant: str, archive: Path) -> str:
        """`` (k of n jobs)`` where only k of the n jobs of the claim's presets under ``variant`` are archived (a
        measurement from part of a sweep), ``to T of T_end tau`` for each archived job that is partial; else
        ''."""
        presets = self.presets(claim)
        mine = [j for j in self.jobs if j.variant == variant and j.preset in presets]
        recs = [(j, record(j, archive)) for j in mine]
        done = [(j, r) for j, r in recs if r is not None]
        notes = [f"{len(done)} of {len(mine)} jobs"] if 0 < len(done) < len(mine) else []
        partial = [(j, r[1]) for j, r in done if not is_complete(r[1])]
        if len(partial) == 1 and len(done) == 1:
            notes.append(reach_text(partial[0][1]))
        else:
            notes += [f"{j.preset}/{j.name} {reach_text(info)}" for j, info in partial]
        return f" ({'; '.join(notes)})" if notes else ""


def base_runs_for(jobs: Sequence[Job], archive: Path, variant: str) -> dict[str, list] | None:
    """The archived base runs by preset of the jobs that ``variant`` ran too, each cut to the time the variant's
    run reached where that run is partial (analysis.analyse_until): a check is compared with the base runs over
    the same jobs and span, not with runs it has no counterpart of (run 1's dt/2 check with run 3's onset) or
    with their end. None where that is every archived base run, uncut (the base measurement serves)."""
    out: dict[str, list] = {}
    differs = False
    for job in jobs:
        rec = record(job, archive) if job.variant == "base" else None
        if rec is None:
            continue
        other = record(dataclasses.replace(job, variant=variant), archive)
        if other is None:
            differs = True
            continue
        ds = open_run(rec[0])
        if not is_complete(other[1]):
            ds, differs = analyse_until(ds, float(other[1]["t"])), True
        out.setdefault(job.preset, []).append(ds)
    return out if differs and out else None


def side_results(claims: Sequence[Claim], side: Side, archive: Path):
    """(opened runs by variant, measurements by claim and variant, share texts by claim and variant); under
    ``(claim, "base-for-" + variant)`` the base runs' measurement over the variant's jobs and span
    (:func:`base_runs_for`), where those differ from the base runs."""
    opened = {v: open_runs(side.jobs, archive, v) for v in side.variants}
    results = {c.key: {v: measure(c, opened[v], side.small) for v in side.variants} for c in claims}
    for v in side.checks:
        like = base_runs_for(side.jobs, archive, v)
        if like is not None:
            for c in claims:
                results[c.key][f"base-for-{v}"] = measure(c, like, side.small)
    shares = {(c.key, v): side.share(c, v, archive) for c in claims for v in side.variants}
    return opened, results, shares


def check_marks(claim: Claim, side: Side, results, shares) -> list[str]:
    """Per check of the side: same / **moves** / not run (with its share; against the base runs of the check's
    jobs over its span, :func:`base_runs_for`), or - where it does not apply."""
    r, marks = results[claim.key], []
    for v in side.checks:
        if not side.applies(claim, v):
            marks.append("-")
            continue
        m = moved(claim, r.get(f"base-for-{v}", r["base"]), r[v])
        marks.append(("not run" if m is None else "**moves**" if m else "same") + shares[claim.key, v])
    return marks


def run_lines(claim: Claim, side: Side, archive: Path, label: str = "Run") -> list[str]:
    """One line per archived run of the claim's presets on this side: its command, grid, wall time and machine;
    a full-size run's how far it got, its rate and a line per member (``run_summary``)."""
    lines = []
    for job in side.jobs:
        rec = record(job, archive)
        if job.preset not in side.presets(claim) or rec is None:
            continue
        path, info = rec
        with open_run(path, load=not side.small) as ds:
            grid = grid_text(ds)
            extra = []
            if not side.small:
                extra.append(f"{reach_text(info) or 'complete'}, {run_rate(ds, info, job.start):.3g} cell-updates/s")
                if info.get("start"):
                    extra.append(f"started from {info['start']}")
                if info.get("replaces"):
                    extra.append(info["replaces"])
            summary = [] if side.small else run_summary(ds)
        twin = f" (the run of `{info['same_as']}`, the same config)" if info.get("same_as") else ""
        lines.append(f"- {label} `{job.directory(archive).relative_to(archive).as_posix()}`{twin}: "
                     f"`{info.get('command', '?')}`; {grid}; "
                     f"{wall_text(info)}"
                     + (f", finished {info['finished'][:10]}" if info.get("finished") and is_complete(info) else "")
                     + "".join(f"; {e}" for e in extra))
        lines += [f"  - {m}" for m in summary]
        if not side.small and job.variant == "base":
            lines += [f"  - {text}" for text in kink_lines(job, archive) + check_lines(job, archive)]
        elif not side.small:
            lines += [f"  - {text}" for text in base_lines(job, path, archive)]
    return lines


def base_lines(job: Job, path: Path, archive: Path) -> list[str]:
    """A full-size numerics check's run (series ``path``) against its base run where that is archived, over the
    span both reached (:func:`torchfrac.output.reproduction.against_base`)."""
    base = record(dataclasses.replace(job, variant="base"), archive)
    if base is None:
        return []
    own, start = record(job, archive), job.start or 0.0
    if own is not None and float(own[1].get("t") or 0.0) < start:  # an earlier start's archive of the check
        return [(f"archived from an earlier start of this check ({own[1].get('start', 'its start not recorded')}), "
                 f"before it moved to t = {start:g} tau: compared with the base run once the check from there is")]
    with open_run(path, load=True) as ds, open_run(base[0], load=True) as b:
        return against_base(ds, b, start=start)


def check_lines(job: Job, archive: Path) -> list[str]:
    """The checks run from one of the (base) job's checkpoints, kept by hand in ARCHIVE/PRESET/checks/JOB-LABEL/
    (series.nc and a reproduce.json with ``what``, ``result``, ``command``, ``wall_s``, ``machine``), one line
    each."""
    lines = []
    for f in sorted((archive / job.preset / "checks").glob(f"{job.name}-*/reproduce.json")):
        info = json.loads(f.read_text())
        lines.append(f"Check `{f.parent.relative_to(archive).as_posix()}`: {info.get('what', '?')}: "
                     f"{info.get('result', '?')} (`{info.get('command', '?')}`; "
                     f"{wall_text(info)})")
    return lines


def kink_text(where: str, info: dict, r: dict) -> str:
    """One kink study's line: ``info`` the study's kick (offset_xi, sponge, run_for_tau, window_xi; ``reach``
    where it is partial), ``r`` a member's response (t_kick, d_kick and torchfrac.analysis.kink's fit, regime,
    v_end)."""
    def num(key: str, fmt: str = ".2g") -> str:
        v = r.get(key)
        return "-" if v is None or (isinstance(v, float) and not math.isfinite(v)) else format(v, fmt)

    run_for = f"{info['run_for_tau']:g} tau" + (f" ({info['reach']})" if info.get("reach") else "")
    return (f"Kink study `{where}`: the path kicked {info['offset_xi']:g} xi sideways at t = {r['t_kick']:.0f} tau "
            f"(d = {r['d_kick']:.0f} xi), sponges {'on' if info['sponge'] else 'off'}, run on {run_for}: it settled "
            f"{num('offset')} xi off its line; the wiggle about the line {num('kick_window')} xi in the kick's window "
            f"of {info['window_xi']:.3g} xi, then {num('initial')} -> {num('final')} xi over {r['windows']} windows "
            f"(drop {num('drop', '.3g')}x; rate {num('rate')} +- {num('rate_err')} 1/xi): **{r['verdict']}**"
            f"{_own_level(r)}; {r['regime']} at {r['v_end']:.3f} c_s")


def _own_level(r: dict) -> str:
    """The kink line's clause on the path's own wiggle before the kick (``before``, ``back_at``, ``final``); empty
    where the fit has no such level (a study archived before it was measured)."""
    def finite(key: str) -> bool:
        return isinstance(r.get(key), float | int) and math.isfinite(r[key])

    if not finite("before") or r["before"] <= 0:
        return ""
    back = f"{r['back_at']:.0f} xi after the kick" if finite("back_at") else "in no window"
    last = f"; its last window {r['final'] / r['before']:.2g}x that level" if finite("final") else ""
    return f" (the path's own wiggle before the kick {r['before']:.2g} xi; back within {BACK:g}x of it {back}{last})"


def kink_lines(job: Job, archive: Path) -> list[str]:
    """The kink studies of this (base) job, one line each: those kept by hand (scripts/studies/kink.py --archive
    into ARCHIVE/PRESET/kink/JOB/LABEL/kink.json), then the campaign's (:data:`KINK_VARIANTS`, their series
    fitted here in windows of torchfrac.analysis.kink.WINDOW, :func:`torchfrac.analysis.kink.kick_response`)."""
    lines = []
    for f in sorted((archive / job.preset / "kink" / job.name).glob("*/kink.json")):
        info = json.loads(f.read_text())
        lines += [kink_text(f.parent.relative_to(archive).as_posix(), info, r) for r in info["members"]]
    for v in KINK_VARIANTS:
        study = dataclasses.replace(job, variant=v)
        rec = record(study, archive)
        if rec is None:
            continue
        path, manifest = rec
        with open_run(path, load=True) as ds:
            cfg = yaml.safe_load(str(ds.attrs.get("config", ""))) or {}
            kick, geo = cfg.get("kick", {}), cfg.get("geometry", {})
            t_kick = float(kick.get("at") or math.nan)
            info = {"offset_xi": float(kick.get("offset", math.nan)), "sponge": float(geo.get("sponge_strength", 1)) > 0,
                    "run_for_tau": float(cfg.get("time", {}).get("t_end", math.nan)) - t_kick,
                    "window_xi": WINDOW, "reach": reach_text(manifest)}
            for m in members({"run": ds}):
                r = kick_response(m.time, m.series("d"), m.series("tip_y"), t_kick, info["window_xi"])
                r.update(t_kick=t_kick, regime=m.regime, v_end=float(m.series("v")[-1]))
                lines.append(kink_text(study.directory(archive).relative_to(archive).as_posix(), info, r))
    return lines


def write_document(claims: Sequence[Claim], small: Side, full: Side, archive: Path, doc: Path) -> None:
    """docs/reproduction.md: the table (small presets' columns, then the full-size ones) and a section per
    claim, from the archive."""
    s_opened, s_results, s_shares = side_results(claims, small, archive)
    f_opened, f_results, f_shares = side_results(claims, full, archive)
    rate = cell_rate(small.jobs, archive)
    checks = small.checks
    described = list(dict.fromkeys([*checks, *full.checks]))
    lines = ["# Reproducing Chen, Bouchbinder & Karma, Nature Physics 13, 1186 (2017)", "",
             (f"Generated by `python scripts/studies/reproduce.py --report` (torchfrac {__version__}) on "
             f"{datetime.now(UTC):%Y-%m-%d %H:%M} UTC from the runs archived under `{shown(archive)}`; do not edit "
             "by hand (the text around the numbers is in the script and `torchfrac/output/reproduction.py`)."), "",
             ("Verdicts: *agrees* / *disagrees* with the band in the claim's test, *partly* (some members), "
             "*not shown* (the runs ran but cannot show it), *not run*. A numerics check "
             f"({', '.join(f'{v}: {VARIANTS[v].description}' for v in described) or 'none selected'}) says *same* "
             "or **moves** (another verdict, or the key number further apart than its tolerance and uncertainties); "
             "a claim that moves is not counted as agreement; \"(k of n jobs)\" after a verdict: measured from "
             "the k jobs of the sweep archived so far; \"(to T of T_end tau)\": from a run still in progress (or "
             "stopped), as far as it got. The first columns are the small presets' (H <= 80 xi, 2-core CPU), the "
             "last three the paper's sizes (H = 106-300 xi, the campaign of issue 43)."), "",
             "| " + " | ".join(["claim", "paper", "measured", "verdict", *checks, "full size: measured",
                                "full-size verdict", "full-size checks"]) + " |",
             "|---|---|---|---|" + "---|" * (len(checks) + 3)]
    for c in claims:
        r, fr = s_results[c.key], f_results[c.key]
        f_marks = [f"{v}: {m}" for v, m in zip(full.checks, check_marks(c, full, f_results, f_shares), strict=True)
                   if m != "-"]
        f_value = fr["base"].value if c.full else "-"
        f_verdict = fr["base"].verdict + f_shares[c.key, "base"] if c.full else "-"
        lines.append("| " + " | ".join([c.claim, c.paper, r["base"].value, r["base"].verdict + s_shares[c.key, "base"],
                                        *check_marks(c, small, s_results, s_shares), f_value, f_verdict,
                                        "; ".join(f_marks) or "-"]) + " |")
    lines.append("")
    for c in claims:
        presets = small.presets(c)
        lines += [f"## {c.claim}", "", f"- Paper: {c.paper}. Test: {c.test}."]
        for v in [v for v in small.variants if small.applies(c, v)] if presets else ["base"]:
            lines.append(f"- Measured ({v}{s_shares[c.key, v]}): {s_results[c.key][v].value} -> "
                         f"**{s_results[c.key][v].verdict}**")
        lines += run_lines(c, small, archive)
        missing = sorted({j.directory(archive).relative_to(archive).as_posix() for j in small.jobs
                          if j.preset in presets and record(j, archive) is None})
        if missing:
            lines.append(f"- Not run yet: {', '.join(missing)}")
        if c.needs and s_results[c.key]["base"].verdict in ("not shown", "not run"):
            lines.append(f"- What it needs: {c.needs}.")
        fig = figure_for(c, s_opened.get("base", {}), doc.parent / "reproduction")
        if fig is not None:
            lines.append(f"- Figure: ![{c.key}]({fig.relative_to(doc.parent).as_posix()})")
        if c.full:
            ran = [v for v in full.variants if any(record(j, archive) for j in full.jobs
                                                   if j.variant == v and j.preset in c.full)]
            for v in ran:
                lines.append(f"- Full size, measured ({v}{f_shares[c.key, v]}): {f_results[c.key][v].value} -> "
                             f"**{f_results[c.key][v].verdict}**")
            lines += run_lines(c, full, archive, "Full-size run")
            todo = [j.directory(archive).relative_to(archive).as_posix() for j in full.jobs
                    if j.preset in c.full and record(j, archive) is None]
            if todo:
                lines.append(f"- Full size, not run yet: {', '.join(todo)}")
            fig = figure_for(c, f_opened.get("base", {}), doc.parent / "reproduction", "_full")
            if fig is not None:
                lines.append(f"- Full-size figure: ![{c.key}_full]({fig.relative_to(doc.parent).as_posix()})")
            lines.append("- Full size: " + "; ".join(full_cost(p, rate) for p in c.full)
                         + f" ({rate:.2g} cell-updates/s, the median of the small runs here).")
        lines.append("")
    doc.parent.mkdir(parents=True, exist_ok=True)
    doc.write_text("\n".join(lines))
    print(f"wrote {doc}")


def small_side(claims: Sequence[Claim], variants: Sequence[str], small: bool = True) -> Side:
    """The jobs of every preset the claims read (small or full), each of its sweep's jobs under each variant
    that applies to it, the base runs first and each group cheapest first."""
    presets = list(dict.fromkeys(p for c in claims for p in (c.small if small else c.full)))
    jobs = [Job(p, i, tuple(job), v) for p in presets for i, job in enumerate(sweep_jobs(p))
            for v in variants if VARIANTS[v].applies(p)]
    jobs.sort(key=lambda j: (list(variants).index(j.variant),
                             math.prod(config_work([f"experiment={j.preset}", *overrides(j)]))))
    return Side(small, tuple(jobs), tuple(variants))


def full_side(claims: Sequence[Claim], archive: Path) -> Side:
    """The campaign's jobs, and any other full-size job of the claims' presets already archived (a sweep's
    batch job run on a GPU, say)."""
    jobs = [j for j in campaign_jobs(archive) if not VARIANTS[j.variant].study]  # studies: under their base run
    variants = list(dict.fromkeys(["base", *(j.variant for j in jobs)]))
    presets = list(dict.fromkeys(p for c in claims for p in c.full))
    for p in presets:
        for i, job in enumerate(sweep_jobs(p)):
            for v in (v for v in VARIANTS if not VARIANTS[v].study):
                j = Job(p, i, tuple(job), v)
                if (all(k.directory(archive) != j.directory(archive) for k in jobs) and VARIANTS[v].applies(p)
                        and record(j, archive) is not None):
                    jobs.append(j)
                    variants += [v] if v not in variants else []
    return Side(False, tuple(jobs), tuple(variants))


def background(argv: Sequence[str], runs: Path) -> int:
    """Start this script with ``argv`` (less ``--background``) detached from the terminal, its output appended
    to RUNS/reproduce.log; print how to follow and stop it."""
    runs.mkdir(parents=True, exist_ok=True)
    log = runs / "reproduce.log"
    args = [a for a in argv if a != "--background"]
    with open(log, "a") as out:
        out.write(f"\n[{datetime.now():%Y-%m-%d %H:%M:%S}] reproduce.py {' '.join(args)}\n")
        out.flush()
        proc = subprocess.Popen([sys.executable, str(Path(__file__).resolve()), *args], stdout=out,
                                stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, cwd=ROOT, start_new_session=True)
    print(f"reproduce.py runs in the background: pid {proc.pid}, log {log} (tail -f it); `kill {proc.pid}` stops "
          "it, its job checkpointing first; the next call resumes the job")
    return 0


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    which = ap.add_mutually_exclusive_group()
    which.add_argument("--small", action="store_true", help="run the 2-core presets (default: the paper's grids)")
    which.add_argument("--campaign", action="store_true",
                       help="run the full-size campaign's jobs in their order (issue 43; --claims/--checks unused)")
    ap.add_argument("--claims", nargs="+", default=None, help="claim keys (default: all)")
    checks = [v for v in VARIANTS if v != "base" and not VARIANTS[v].study]
    ap.add_argument("--checks", nargs="*", default=[v for v in checks if VARIANTS[v].default], choices=checks,
                    help="numerics checks run beside each base run (default: "
                         f"{', '.join(v for v in checks if VARIANTS[v].default)})")
    ap.add_argument("--runs", type=Path, default=None,
                    help=f"run directory root (default: ${RUNS_ENV}, else ~/torchfrac-runs: outside the checkout)")
    ap.add_argument("--archive", type=Path, default=ROOT / "docs" / "reproduction" / "runs",
                    help="where the runs' series are kept (in git) and the document is written from")
    ap.add_argument("--doc", type=Path, default=ROOT / "docs" / "reproduction.md", help="document to write")
    ap.add_argument("--deadline", type=float, default=None, help="minutes after which no job is started and a "
                    "running one is stopped (it checkpoints; the next call resumes it)")
    ap.add_argument("--threads", type=int, default=None,
                    help="solver.threads of the jobs (default: torch's, all cores)")
    ap.add_argument("--slots", type=int, default=1,
                    help="jobs run side by side, each next one starting as one ends (default 1; with more, "
                         "--threads defaults to cores / slots)")
    ap.add_argument("--archive-every", type=float, default=ARCHIVE_EVERY,
                    help="seconds between archivings of a running job's series so far")
    ap.add_argument("--background", action="store_true", help="run detached; log to RUNS/reproduce.log")
    mode = ap.add_mutually_exclusive_group()
    mode.add_argument("--dry-run", action="store_true", help="list the runs and commands; run and write nothing")
    mode.add_argument("--status", action="store_true",
                      help="the running jobs in RUNS: how far each is, its pace and hours left; run nothing")
    mode.add_argument("--report", action="store_true",
                      help="archive the runs there (complete or so far) and write the document; run nothing")
    a = ap.parse_args(argv)
    runs = (a.runs or default_runs()).expanduser().resolve()
    if a.background:
        return background([*argv, *([] if a.runs else ["--runs", str(runs)])], runs)
    if a.status:
        print("\n".join(live(runs)))
        return 0
    claims = [strain_claim(), *paper_claims()]
    known = [c.key for c in claims]
    if a.claims:
        unknown = sorted(set(a.claims) - set(known))
        if unknown:
            print(f"reproduce: unknown claim(s) {', '.join(unknown)}; known: {', '.join(known)}", file=sys.stderr)
            return 2
        claims = [c for c in claims if c.key in a.claims]
    archive = a.archive.resolve()
    small = small_side(claims, ["base", *a.checks])
    full = full_side(claims, archive)
    todo = (list(campaign_jobs(archive, runs)) if a.campaign else list(small.jobs) if a.small
            else list(small_side(claims, ["base", *a.checks], small=False).jobs))
    if a.dry_run:
        same = twins(todo)

        rate = slot_rate(todo, archive, machine()) if a.campaign else math.nan
        hours = {job: 0.0 if job in same else hours_left(job, archive, rate, runs) for job in todo} if a.campaign else {}

        def left(job: Job) -> str:
            h = hours.get(job, math.nan)
            return f", ~{h:.1f} h" if math.isfinite(h) and h > 0 else ""

        def again(job: Job) -> str:
            return restart_text(job, archive, runs) if a.campaign else ""

        for job in todo:
            rec = record(job, archive)
            state = ("archived" if rec and reaches(job, rec[1]) else
                     f"to extend (complete to {float(rec[1].get('t_end', math.nan)):.0f} of {job_t_end(job):.0f} tau"
                     f"{again(job)}{left(job)})" if rec and is_complete(rec[1]) else f"partial ({reach_text(rec[1])}{again(job)}{left(job)})"
                     if rec else "completed" if completed(job.directory(runs)) else f"to run{left(job)}")
            start = [] if job.start is None else [f"resume=(the base run's t = {job.start:g} tau checkpoint)"]
            if not job.archived:
                start.append(f"(not archived: the start of the check after it, t = {job_t_end(job):g} tau)")
            twin = f" (the same run as {same[job].preset}/{same[job].variant}/{same[job].name})" if job in same else ""
            print(f"{state:9s}{twin} {' '.join([*command(job, runs, threads=a.threads)[1:], *start])}")
        if a.campaign:
            total = sum(hours.values())
            print(f"{sum(h > 0 for h in hours.values())} jobs left: ~{total:.0f} slot-hours (one-thread jobs at "
                  f"{rate:.3g} node-steps/s each, the median of the archived jobs' own rates, this CPU's where any ran on it; partial jobs at "
                  f"their own), ~{total / a.slots:.0f} h of wall time with --slots {a.slots}")
        return 0
    if not a.report:
        lock = lock_runs(runs)
        stop_at = None if a.deadline is None else time.time() + 60 * a.deadline
        threads = a.threads or (max(1, (os.cpu_count() or 1) // a.slots) if a.slots > 1 else None)
        with Stop() as stop:
            run_jobs(todo, runs, archive, stop_at, stop, threads, a.archive_every, a.slots,
                     refresh=(lambda: campaign_jobs(archive, runs)) if a.campaign else None)
            if stop.received:
                print(f"reproduce: stopped by {stop.name}", flush=True)
        lock.close()
    else:
        for job in {*small.jobs, *full.jobs, *todo}:
            archive_job(job, runs, archive)
    write_document(claims, small, full, archive, a.doc)
    return 0


if __name__ == "__main__":
    sys.exit(main())
