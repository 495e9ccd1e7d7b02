"""Reproduce Chen, Bouchbinder & Karma 2017: run the presets, measure each claim, write docs/reproduction.md.

    python scripts/reproduce.py --small                      # run what is missing, then write the document
    python scripts/reproduce.py --small --dry-run            # list the runs and their commands, run nothing
    python scripts/reproduce.py --small --report             # the document from the runs already there
    python scripts/reproduce.py --small --claims f_one lefm --checks dt4 --deadline 50
    python scripts/reproduce.py                              # the paper's grids (GPU jobs)

The claims and their tests are torchfrac.output.reproduction's (``paper_claims``) plus the background strain,
computed here from the paper's loads (``torchfrac.geometry.background_strain``). Every job of every preset a
selected claim reads (a sweep's jobs one by one) runs under each selected numerics variant
(``reproduction.VARIANTS``: base; dt4 = dt/4 and time.phi_keep=0; fine = the next finer grid, Delta 0.21 ->
0.15 -> 0.105 xi, dt <= Delta/60 tau/xi, phi_keep=0; jmin = material.J_min=0.1; seeds = noise.seed=[0,1,2] as
one batch, only for the presets whose crack oscillates, ``reproduction.ENSEMBLE_PRESETS``) as

    python -m torchfrac experiment=PRESET [job overrides] [variant overrides] hydra.run.dir=RUNS/PRESET/VARIANT/jobN

one after another, the base runs first and each group cheapest first (members x nodes x steps). A job whose
``status.json`` says completed is not run again; one that stopped early (its checkpoint there) is moved to
``jobN.part`` and resumed from it. ``--deadline MIN`` starts no job after MIN
minutes and stops a running one then with SIGTERM (it checkpoints; the next call resumes it). Each job's
``reproduce.json`` keeps its command, wall time (s, summed over resumes) and the machine. A completed job is
archived under ``--archive`` (default ``docs/reproduction/runs``, kept in git) as ``PRESET/VARIANT/jobN/``
``series.nc`` (its run.nc without the field snapshots) and ``reproduce.json``; an archived job is not run again,
so the runs of several sessions (and machines) add up, and the document is written from the archive.

The document: a summary table (claim, paper, measured, verdict, whether the answer moves under each numerics
check), then per claim the test, each run's command, grid (H, W, Delta, dt), wall time and machine, the measured
value under every variant, a figure (torchfrac.output.figures' panel, PNG beside the document) and, for the
full-size presets, the node-steps and their cost at the cell-update rate the small runs measured here.
"""

from __future__ import annotations

import argparse
import functools
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from torchfrac import __version__
from torchfrac.config import compose, resolve, sweep_jobs
from torchfrac.geometry import background_strain, grid_from_lengths
from torchfrac.output.collect import open_run, without_snapshots
from torchfrac.output.figures import DPI, FIGURES, MissingData, prepare
from torchfrac.output.netcdf import write_netcdf
from torchfrac.output.reproduction import VARIANTS, Claim, Measurement, measure, moved, paper_claims
from torchfrac.progress import cpu_model

STRAIN_LOADS = (("fig3a", 2.6, 3.62), ("fig3b", 3.0, 8.90))
"""(preset, G0/Gamma0, the paper's eps_yy in %) of the background-strain row."""


@dataclass(frozen=True)
class Job:
    """One run: ``preset``'s sweep job ``index`` (its overrides ``job``) under numerics ``variant``."""

    preset: str
    index: int
    job: tuple[str, ...]
    variant: str

    def directory(self, runs: Path) -> Path:
        return runs / self.preset / self.variant / f"job{self.index}"


def machine() -> str:
    """The CPU model and core count, and the GPU where torch sees one."""
    text = f"{cpu_model()}, {os.cpu_count()} cores"
    try:
        import torch

        if torch.cuda.is_available():
            text += f", {torch.cuda.get_device_name(0)}"
    except ImportError:
        pass
    return text


def job_config(job: Job):
    """The composed config of the job's preset and sweep overrides (before the variant)."""
    return compose([f"experiment={job.preset}", *job.job])


@functools.cache
def overrides(job: Job) -> tuple[str, ...]:
    """The job's overrides and its variant's, the variant winning where both set a key."""
    cfg = job_config(job)
    extra = VARIANTS[job.variant].overrides(float(cfg.geometry.H), float(cfg.geometry.W), float(cfg.grid.dx),
                                            float(cfg.time.dt))
    merged = {o.split("=", 1)[0]: o for o in job.job}
    merged.update({o.split("=", 1)[0]: o for o in extra})
    return tuple(merged.values())


def command(job: Job, runs: Path, resume: Path | None = None) -> list[str]:
    cmd = [sys.executable, "-m", "torchfrac", f"experiment={job.preset}", *overrides(job),
           f"hydra.run.dir={shown(job.directory(runs))}"]
    return [*cmd, f"resume={shown(resume)}"] if resume else cmd


def archive_job(job: Job, runs: Path, archive: Path) -> bool:
    """Copy a completed run's series (run.nc less the snapshots) and manifest to the archive; True if archived."""
    src, dst = job.directory(runs), job.directory(archive)
    if not completed(src):
        return (dst / "series.nc").is_file()
    if (dst / "series.nc").is_file() and (dst / "series.nc").stat().st_mtime >= (src / "run.nc").stat().st_mtime:
        return True
    with open_run(src / "run.nc") as ds:
        series = without_snapshots(ds)
        series.attrs["history"] = (str(ds.attrs.get("history", "")).rstrip("\n") + "\n"
                                   f"{datetime.now(UTC):%Y-%m-%dT%H:%M:%SZ} scripts/reproduce.py: archived the series "
                                   "of run.nc (snapshots dropped)").lstrip("\n")
        dst.mkdir(parents=True, exist_ok=True)
        write_netcdf(series, dst / "series.nc")
    manifest = _manifest(src)
    (dst / "reproduce.json").write_text(json.dumps(manifest, indent=1))
    return True


def record(job: Job, archive: Path) -> tuple[Path, dict] | None:
    """The archived series file of a job and its manifest; None where the job has not been archived."""
    d = job.directory(archive)
    return (d / "series.nc", _manifest(d)) if (d / "series.nc").is_file() else None


def completed(directory: Path) -> bool:
    try:
        status = json.loads((directory / "status.json").read_text())
    except (OSError, ValueError):
        return False
    return status.get("run_status") == "completed" and (directory / "run.nc").is_file()


def run_job(job: Job, runs: Path, archive: Path, stop_at: float | None) -> str:
    """Run (or resume) one job and archive it once completed; returns what happened."""
    d = job.directory(runs)
    if archive_job(job, runs, archive):
        return "done before"
    if stop_at is not None and time.time() >= stop_at:
        return "not started (deadline)"
    resume, wall_before = None, 0.0
    if (d / "checkpoint.pt").is_file():
        part = d.with_name(d.name + ".part")
        if part.exists():
            shutil.rmtree(part)
        d.rename(part)
        resume = part
        wall_before = float(_manifest(part).get("wall_s") or 0.0)
    elif d.exists():
        shutil.rmtree(d)
    cmd = command(job, runs, resume)
    d.mkdir(parents=True, exist_ok=True)
    print(f"[{datetime.now():%H:%M:%S}] {' '.join(cmd[1:])}", flush=True)
    t0 = time.time()
    with open(d / "reproduce.log", "w") as log:
        proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, cwd=ROOT)
        try:
            rc = proc.wait(timeout=None if stop_at is None else max(1.0, stop_at - time.time()))
        except subprocess.TimeoutExpired:
            proc.send_signal(signal.SIGTERM)
            rc = proc.wait()
    wall = wall_before + time.time() - t0
    (d / "reproduce.json").write_text(json.dumps(
        {"command": "python " + " ".join(cmd[1:]), "wall_s": round(wall, 1), "machine": machine(), "exit_code": rc,
         "finished": datetime.now(UTC).isoformat(timespec="seconds")}, indent=1))
    archive_job(job, runs, archive)
    return f"exit {rc} after {wall:.0f} s"


def _manifest(directory: Path) -> dict:
    """The job's reproduce.json; for a run made otherwise (no such file), the wall time of its status.json."""
    for name in ("reproduce.json", "status.json"):
        try:
            info = json.loads((directory / name).read_text())
        except (OSError, ValueError):
            continue
        return info if name == "reproduce.json" else {"wall_s": info.get("wall_s")}
    return {}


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


def shown(path: Path) -> str:
    """The path relative to the repository where it lies inside it."""
    try:
        return path.relative_to(ROOT).as_posix()
    except ValueError:
        return str(path)


def grid_text(ds) -> str:
    a = ds.attrs
    return (f"H = {float(a['H']):.5g}, W = {float(a['W']):.5g} xi, Delta = {float(a['dx']):g} xi, "
            f"dt = {float(a['dt']):g} tau, {ds.sizes['member']} member(s) of {int(a['nx']) * int(a['ny']) / 1e3:.0f}k "
            f"nodes")


def cell_rate(jobs: Sequence[Job], archive: Path) -> float:
    """Cell-updates/s of the archived runs (median): members x nodes x steps / wall."""
    rates = []
    for job in jobs:
        rec = record(job, archive)
        if rec is not None and rec[1].get("wall_s"):
            with open_run(rec[0], load=False) as ds:
                a = ds.attrs
                rates.append(ds.sizes["member"] * int(a["nx"]) * int(a["ny"]) * int(a["steps"])
                             / float(rec[1]["wall_s"]))
    return float(sorted(rates)[len(rates) // 2]) if rates else float("nan")


def node_steps(overrides: list[str]) -> tuple[int, int, int]:
    """(members, nodes per member, steps) of the run these overrides compose."""
    cfg = compose(overrides)
    nodes = grid_from_lengths(float(cfg.geometry.H), float(cfg.geometry.W), float(cfg.grid.dx)).n_cells
    return len(resolve(cfg).members), nodes, round(cfg.time.t_end / cfg.time.dt)


def full_cost(preset: str, rate: float) -> str:
    """Node-steps of a full-size preset (every job of its sweep) and their cost at ``rate`` cell-updates/s."""
    total, parts = 0.0, []
    for job in sweep_jobs(preset):
        n, nodes, steps = node_steps([f"experiment={preset}", *job])
        total += n * nodes * steps
        parts.append(f"{n} x {nodes / 1e6:.1f}M nodes x {steps:.2g} steps")
    hours = total / rate / 3600 if math.isfinite(rate) else float("nan")
    return f"`{preset}`: {' + '.join(parts)} = {total:.2g} cell-updates, {hours:.0f} h at this CPU's rate"


def figure_for(claim: Claim, runs: dict[str, list], out: Path) -> Path | None:
    """The claim's panel drawn from its base runs as ``out/<claim>.png``; None where the data cannot give it."""
    datasets = {f"{p}[{i}]": ds for p in claim.small + claim.full for i, ds in enumerate(runs.get(p, ()))}
    if not claim.figure or not datasets:
        return None
    try:
        fig = FIGURES[claim.figure](prepare(datasets))
    except MissingData:
        return None
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"{claim.key}.png"
    fig.savefig(path, dpi=DPI)
    return path


def applies(claim: Claim, variant: str, small: bool) -> bool:
    """Whether the check ``variant`` is run for any of the claim's presets (a claim computed from the load has
    none)."""
    return any(VARIANTS[variant].applies(p) for p in (claim.small if small else claim.full))


def share(claim: Claim, variant: str, jobs: Sequence[Job], archive: Path, small: bool) -> str:
    """`` (k of n jobs)`` where only k of the n jobs of the claim's presets under ``variant`` are archived (a
    measurement from part of a sweep), else ''."""
    presets = claim.small if small else claim.full
    mine = [j for j in jobs if j.variant == variant and j.preset in presets]
    done = sum(record(j, archive) is not None for j in mine)
    return f" ({done} of {len(mine)} jobs)" if 0 < done < len(mine) else ""


def write_document(claims: Sequence[Claim], jobs: Sequence[Job], archive: Path, doc: Path, variants: Sequence[str],
                   small: bool) -> None:
    opened = {v: open_runs(jobs, archive, v) for v in variants}
    results = {c.key: {v: measure(c, opened[v], small) for v in variants} for c in claims}
    shares = {(c.key, v): share(c, v, jobs, archive, small) for c in claims for v in variants}
    rate = cell_rate(jobs, archive)
    checks = [v for v in variants if v != "base"]
    lines = ["# Reproducing Chen, Bouchbinder & Karma, Nature Physics 13, 1186 (2017)", "",
             (f"Generated by `python scripts/reproduce.py{' --small' if small else ''}` (torchfrac {__version__}) on "
             f"{datetime.now(UTC):%Y-%m-%d %H:%M} UTC from the runs archived under `{shown(archive)}`; do not edit "
             "by hand (the text around the numbers is in the script and `torchfrac/output/reproduction.py`)."), "",
             ("Verdicts: *agrees* / *disagrees* with the band in the claim's test, *partly* (some members), "
             "*not shown* (the runs ran but cannot show it), *not run*. A numerics check "
             f"({', '.join(f'{v}: {VARIANTS[v].description}' for v in checks) or 'none selected'}) says *same* or "
             "**moves** (another verdict, or the key number further apart than its tolerance and uncertainties); "
             "a claim that moves is not counted as agreement; \"(k of n jobs)\" after a verdict: measured from "
             "the k jobs of the sweep archived so far."), "",
             "| " + " | ".join(["claim", "paper", "measured", "verdict", *checks]) + " |",
             "|---|---|---|---|" + "---|" * len(checks)]
    for c in claims:
        r = results[c.key]
        marks = []
        for v in checks:
            if not applies(c, v, small):
                marks.append("-")
                continue
            m = moved(c, r["base"], r[v])
            marks.append(("not run" if m is None else "**moves**" if m else "same") + shares[c.key, v])
        lines.append("| " + " | ".join([c.claim, c.paper, r["base"].value,
                                        r["base"].verdict + shares[c.key, "base"], *marks]) + " |")
    lines.append("")
    for c in claims:
        presets = c.small if small else c.full
        lines += [f"## {c.claim}", "", f"- Paper: {c.paper}. Test: {c.test}."]
        for v in [v for v in variants if applies(c, v, small)] if presets else ["base"]:
            lines.append(f"- Measured ({v}{shares[c.key, v]}): {results[c.key][v].value} -> "
                         f"**{results[c.key][v].verdict}**")
        for job in jobs:
            rec = record(job, archive)
            if job.preset not in presets or rec is None:
                continue
            path, info = rec
            with open_run(path, load=False) as ds:
                grid = grid_text(ds)
            lines.append(f"- Run `{job.directory(archive).relative_to(archive).as_posix()}`: "
                         f"`{info.get('command', '?')}`; {grid}; "
                         f"{float(info.get('wall_s') or 'nan'):.0f} s wall on {info.get('machine', '?')}"
                         + (f", finished {info['finished'][:10]}" if info.get("finished") else ""))
        missing = sorted({j.directory(archive).relative_to(archive).as_posix() for j in jobs
                          if j.preset in presets and record(j, archive) is None})
        if missing:
            lines.append(f"- Not run yet: {', '.join(missing)}")
        if small and c.needs and results[c.key]["base"].verdict in ("not shown", "not run"):
            lines.append(f"- What it needs: {c.needs}.")
        fig = figure_for(c, opened.get("base", {}), doc.parent / "reproduction")
        if fig is not None:
            lines.append(f"- Figure: ![{c.key}]({fig.relative_to(doc.parent).as_posix()})")
        if small and c.full:
            lines.append("- Full size: " + "; ".join(full_cost(p, rate) for p in c.full)
                         + f" ({rate:.2g} cell-updates/s, the median of the runs here); a GPU's rate is not "
                         "measured yet.")
        lines.append("")
    doc.parent.mkdir(parents=True, exist_ok=True)
    doc.write_text("\n".join(lines))
    print(f"wrote {doc}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--small", action="store_true", help="the 2-core presets (default: the paper's grids)")
    ap.add_argument("--claims", nargs="+", default=None, help="claim keys (default: all)")
    checks = [v for v in VARIANTS if v != "base"]
    ap.add_argument("--checks", nargs="*", default=checks, choices=checks,
                    help=f"numerics checks run beside each base run (default: all of {', '.join(checks)})")
    ap.add_argument("--runs", type=Path, default=ROOT / "outputs" / "reproduce", help="run directory root")
    ap.add_argument("--archive", type=Path, default=ROOT / "docs" / "reproduction" / "runs",
                    help="where completed runs' series are kept (in git) and the document is written from")
    ap.add_argument("--doc", type=Path, default=ROOT / "docs" / "reproduction.md", help="document to write")
    ap.add_argument("--deadline", type=float, default=None, help="minutes after which no job is started and a "
                    "running one is stopped (it checkpoints; the next call resumes it)")
    mode = ap.add_mutually_exclusive_group()
    mode.add_argument("--dry-run", action="store_true", help="list the runs and commands; run and write nothing")
    mode.add_argument("--report", action="store_true",
                      help="archive the completed runs there and write the document; run nothing")
    a = ap.parse_args(argv)
    claims = [strain_claim(), *paper_claims()]
    known = [c.key for c in claims]
    if a.claims:
        unknown = sorted(set(a.claims) - set(known))
        if unknown:
            print(f"reproduce: unknown claim(s) {', '.join(unknown)}; known: {', '.join(known)}", file=sys.stderr)
            return 2
        claims = [c for c in claims if c.key in a.claims]
    variants = ["base", *a.checks]
    presets = list(dict.fromkeys(p for c in claims for p in (c.small if a.small else c.full)))
    jobs = [Job(p, i, tuple(job), v) for p in presets for i, job in enumerate(sweep_jobs(p))
            for v in variants if VARIANTS[v].applies(p)]
    jobs.sort(key=lambda j: (variants.index(j.variant), math.prod(node_steps([f"experiment={j.preset}",
                                                                              *overrides(j)]))))
    runs, archive = a.runs.resolve(), a.archive.resolve()
    if a.dry_run:
        for job in jobs:
            state = ("archived" if record(job, archive) else "completed" if completed(job.directory(runs))
                     else "to run")
            print(f"{state:9s} {' '.join(command(job, runs)[1:])}")
        return 0
    if not a.report:
        stop_at = None if a.deadline is None else time.time() + 60 * a.deadline
        for job in jobs:
            print(f"{job.directory(runs).relative_to(runs)}: {run_job(job, runs, archive, stop_at)}", flush=True)
    else:
        for job in jobs:
            archive_job(job, runs, archive)
    write_document(claims, jobs, archive, a.doc, variants, a.small)
    return 0


if __name__ == "__main__":
    sys.exit(main())
