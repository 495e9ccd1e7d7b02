"""torchfrac.output.reproduction's claims on synthetic runs, and scripts/studies/reproduce.py writing the document."""

from __future__ import annotations

import dataclasses
import json
import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
from helpers import load_script
from test_figures import N, forked, oscillating, run, straight, treadmill_a

from torchfrac.analysis import analyse_run
from torchfrac.derived import GAMMA0_OVER_ECXI
from torchfrac.output import write_netcdf
from torchfrac.output.figures import members
from torchfrac.output.reproduction import (
    VARIANTS,
    Measurement,
    measure_amplitude_ratio,
    measure_gamma,
    measure_lambda_gamma,
    measure_lambda_H,
    measure_splits,
    measure_vc,
    moved,
    paper_claims,
    split_speed,
)

ROOT = Path(__file__).resolve().parent.parent


def centred_cracks(gamma, loads=(2.0, 3.0, 4.0, 6.0), v_end=0.97) -> xr.Dataset:
    """Centred cracks accelerating towards ``v_end`` c_s, G = gamma(v, G0) on the way (Gamma_0)."""
    t = np.linspace(0.0, 100.0, 401)
    tracks = []
    for g0 in loads:
        v = v_end * (1.0 - np.exp(-t / (10.0 + g0)))
        a = 4.0 + 2.0 * np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(t))])
        tracks.append({"tip_x": 100.0 + a / 2, "tip_y": np.zeros_like(t), "d": a / 2 - 2.0, "v": v, "vx": v,
                       "vy": np.zeros_like(t), "G": gamma(v, g0), "crack_length": a, "branches": np.ones_like(t)})
    return run(tracks, list(loads), [1.45] * len(loads), {"geometry": "centered", "H": 40.0, "W": 200.0, "dx": 0.5},
               time=t)


def split_straight(G: float, seed: int, fork: int = 1000) -> dict[str, np.ndarray]:
    """A straight crack that forks at sample ``fork`` without oscillating first."""
    tr = straight(G, seed)
    rng = np.random.default_rng(seed)
    tr["tip_y"][fork:] += np.where(rng.random(N - fork) < 0.5, 3.0, -3.0)
    tr["branches"][fork:] = 2.0
    return tr


def strip(tracks, G0, ell0, H=100.0) -> xr.Dataset:
    return analyse_run(run(tracks, G0, ell0, {"geometry": "treadmill", "H": H, "W": 150.0, "dx": 2.0}))


@pytest.fixture(scope="module")
def osc() -> xr.Dataset:
    return treadmill_a()


def test_gamma_claim_collapse_agrees_and_a_load_dependent_curve_disagrees():
    flat = measure_gamma(members([centred_cracks(lambda v, g0: 1.2 + 0.0 * v)]))
    assert flat.verdict == "agrees" and abs(flat.number - 1.2) < 1e-6 and flat.members == 4
    by_load = measure_gamma(members([centred_cracks(lambda v, g0: 1.0 + 0.1 * g0 + 0.0 * v)]))
    assert by_load.verdict == "disagrees" and "largest spread" in by_load.value
    rising = measure_gamma(members([centred_cracks(lambda v, g0: 1.0 + 2.0 * v**2)]))
    assert rising.verdict == "disagrees" and abs(rising.number - (1 + 2 * 0.92**2)) < 0.03
    slow = measure_gamma(members([centred_cracks(lambda v, g0: 1.2 + 0.0 * v, v_end=0.8)]))
    assert slow.verdict == "not shown" and "does not reach" in slow.value
    assert measure_gamma(members([strip([straight(1.4, 1)], [1.4], [0.29])])).verdict == "not shown"


def test_vc_claim_averages_the_onsets_at_one_ell0_and_a_straight_run_shows_none(osc):
    ms = members([osc])
    at = [m for m in ms if math.isclose(m.ell0, 0.29) and math.isfinite(m.value("v_c"))]
    assert at, "the synthetic oscillating member at ell0 0.29 has an onset"
    vc = np.mean([m.value("v_c") for m in at])
    got = measure_vc(ms, 0.29, lambda v, e: v > 0.0)
    assert got.verdict == "agrees" and got.number == pytest.approx(vc) and got.members == 3
    assert measure_vc(ms, 0.29, lambda v, e: v > 10.0).verdict == "disagrees"
    none = measure_vc(members([strip([straight(1.4, 1), straight(1.8, 2)], [1.4, 1.8], [0.29, 0.29])]), 0.29,
                      lambda v, e: True)
    assert none.verdict == "not shown" and "straight 2" in none.value and math.isnan(none.number)
    assert measure_vc(ms, 0.5, lambda v, e: True).verdict == "not shown"


def test_amplitude_and_wavelength_claims_on_known_paths(osc):
    ms = members([osc])
    ratio = measure_amplitude_ratio(ms)
    sat = [m for m in ms if math.isfinite(m.value("amplitude_sat")) and math.isfinite(m.value("wavelength_sat"))]
    assert ratio.number == pytest.approx(np.mean([m.value("wavelength_sat") / m.value("amplitude_sat") for m in sat]))
    assert ratio.verdict == ("agrees" if 5 <= ratio.number <= 20 else "disagrees")
    line = measure_lambda_gamma(ms)  # lambda = 6 Gamma/mu + 20 xi (test_figures)
    assert line.verdict == "agrees" and abs(line.number - 20.0) < 2.0
    same = [strip([oscillating(2.6, 0.29, seed=s)], [2.6], [0.29], H=h) for s, h in ((1, 100.0), (2, 50.0))]
    assert measure_lambda_H(members(same)).verdict == "agrees"
    other = [strip([oscillating(2.6, 0.29, seed=1)], [2.6], [0.29]),
             strip([oscillating(2.6, 1.45, seed=2)], [2.6], [1.45], H=50.0)]
    assert measure_lambda_H(members(other)).verdict == "disagrees"
    one = measure_lambda_H(members([osc]))
    assert one.verdict == "not shown" and "a crack oscillates only at H = " in one.value
    flat = measure_lambda_H(members([strip([straight(1.8, 1)], [1.8], [0.29], H=h) for h in (40.0, 80.0)]))
    assert flat.verdict == "not shown" and "oscillates at none of H = 40, 80 xi" in flat.value


def test_split_claims_need_every_member_to_split_in_the_band_without_oscillating(osc):
    ds = strip([split_straight(1.8, 1), split_straight(2.2, 2, fork=800)], [1.8, 2.2], [0.29, 0.29])
    ms = members([ds])
    v = [split_speed(m) for m in ms]
    assert all(math.isfinite(x) for x in v) and [m.regime for m in ms] == ["tip_split", "tip_split"]
    assert measure_splits(ms, min(v) - 0.01, max(v) + 0.01, "f = 1").verdict == "agrees"
    assert measure_splits(ms, min(v) - 0.01, min(v) + 0.001, "f = 1").verdict == "partly"
    assert measure_splits(ms, max(v) + 0.1, max(v) + 0.2, "f = 1").verdict == "disagrees"
    oscillated = members([strip([forked(3.0, 8)], [3.0], [0.29])])
    assert measure_splits(oscillated, 0.0, 2.0, "x").verdict != "agrees"
    assert measure_splits(members([strip([straight(1.4, 1)], [1.4], [0.29])]), 0, 2, "x").verdict == "not shown"


def test_moved_compares_verdicts_and_numbers_beyond_tolerance_and_errors():
    claim = next(c for c in paper_claims() if c.key == "vc_029")
    base = Measurement("agrees", "", 0.92, 0.005)
    assert moved(claim, base, Measurement("agrees", "", 0.925, 0.005)) is False
    assert moved(claim, base, Measurement("agrees", "", 0.95, 0.005)) is True
    assert moved(claim, base, Measurement("not shown", "")) is True
    assert moved(claim, base, Measurement("not run", "")) is None


def test_variants_refine_the_grid_ladder_and_respect_the_wake_limit():
    fine = VARIANTS["fine"].overrides
    assert fine(40.11, 100.17, 0.21, 0.005) == ["grid.dx=0.15", "geometry.H=40.05", "geometry.W=100.2",
                                                 "time.dt=0.0025", "time.phi_keep=0"]
    assert fine(40.05, 100.2, 0.15, 0.0025) == ["grid.dx=0.105", "geometry.H=40.005", "geometry.W=100.17",
                                                 "time.dt=0.00175", "time.phi_keep=0"]
    # the crack line stays between node rows: 287 cells across at 0.21 xi -> 401 (not the nearer 402) at 0.15
    assert fine(60.27, 60.27, 0.21, 0.005)[1:3] == ["geometry.H=60.15", "geometry.W=60.3"]
    for H, dx in ((60.27, 0.21), (40.11, 0.21), (40.05, 0.15), (20.1, 0.21), (300.09, 0.21), (20.25, 0.15)):
        finer = float(fine(H, 100.0, dx, 0.005)[0].split("=")[1])
        cells = float(fine(H, 100.0, dx, 0.005)[1].split("=")[1]) / finer
        assert abs(cells - round(cells)) < 1e-6 and round(cells) % 2 == round(H / dx) % 2
        assert abs(cells - H / finer) <= 1 + 1e-6
    assert VARIANTS["dt4"].overrides(40.0, 100.0, 0.21, 0.005) == ["time.dt=0.00125", "time.phi_keep=0"]
    assert VARIANTS["jmin"].overrides(40.0, 100.0, 0.21, 0.005) == ["material.J_min=0.1", "time.dt=0.0025"]
    assert VARIANTS["jmin"].overrides(40.0, 100.0, 0.15, 0.0025) == ["material.J_min=0.1", "time.dt=0.00125"]
    assert VARIANTS["jmin"].overrides(40.0, 100.0, 0.105, 0.00175) == ["material.J_min=0.1", "time.dt=0.000875"]
    from torchfrac.stability import wake_dt_limit

    for dx, dt in ((0.21, 0.005), (0.15, 0.0025), (0.105, 0.00175)):
        step = float(VARIANTS["jmin"].overrides(40.0, 100.0, dx, dt)[1].split("=")[1])
        assert step <= wake_dt_limit(dx, [0.28], "neo_hookean", "degraded", 0.1, 0.1) < 2 * step


def test_seed_ensemble_is_one_batch_of_the_oscillating_presets_member_per_seed():
    from torchfrac.config import compose, resolve

    seeds = VARIANTS["seeds"]
    assert seeds.overrides(40.05, 100.2, 0.15, 0.0025) == ["noise.seed=[0,1,2]"]
    assert seeds.applies("fig2_small_fine") and seeds.applies("fig2") and not seeds.applies("lefm_control_small")
    assert all(VARIANTS[v].applies("lefm_control_small") for v in ("base", "jmin", "dt4", "fine"))
    base = resolve(compose(["experiment=fig2_small_fine"])).members
    batch = resolve(compose(["experiment=fig2_small_fine", *seeds.overrides(0, 0, 0, 0)])).members
    assert [m.seed for m in batch] == [0, 1, 2] and batch[0] == base[0]
    assert {(m.G0_over_Gamma0, m.ell0_over_xi, m.beta) for m in batch} == {(base[0].G0_over_Gamma0,
                                                                            base[0].ell0_over_xi, base[0].beta)}


def test_an_ensemble_over_seeds_gives_the_spread_between_them():
    ms = members([strip([oscillating(2.2, 0.29, seed=k) for k in range(3)], [2.2] * 3, [0.29] * 3)])
    vcs = [m.value("v_c") for m in ms]
    assert all(math.isfinite(v) for v in vcs)
    got = measure_vc(ms, 0.29, lambda v, e: True)
    assert got.number == pytest.approx(np.mean(vcs)) and got.error == pytest.approx(np.std(vcs, ddof=1))
    assert "2.2 seed 0: " in got.value and "2.2 seed 2: " in got.value
    ratio = measure_amplitude_ratio(ms)
    r = [m.value("wavelength_sat") / m.value("amplitude_sat") for m in ms]
    assert ratio.number == pytest.approx(np.mean(r)) and ratio.error == pytest.approx(np.std(r, ddof=1))
    one = measure_vc(ms[:1], 0.29, lambda v, e: True)
    assert "seed" not in one.value and one.error == pytest.approx(ms[0].value("v_c_err"))
    # members at one load in strips of two widths (runs 1 and 3) are told apart by H, not by their (equal) seeds
    two = members([strip([oscillating(1.8, 0.29, seed=0)], [1.8], [0.29], H=h) for h in (106.05, 211.89)])
    got = measure_vc(two, 0.29, lambda v, e: True)
    assert "1.8 H = 106: " in got.value and "1.8 H = 211.9: " in got.value and "seed" not in got.value


def test_every_small_preset_job_composes_under_every_variant():
    from torchfrac.config import compose, resolve

    rep = load_script("reproduce")
    camp = load_campaign()
    presets = {p for c in paper_claims() for p in c.small}
    for preset in sorted(presets):
        for v in (v for v in VARIANTS if not VARIANTS[v].study):  # a study resumes a run (test_campaign's kink tests)
            job = camp.Job(preset, 0, tuple(rep.sweep_jobs(preset)[0]), v)
            resolve(compose([f"experiment={preset}", *camp.overrides(job)]))


def test_reproduction_imports_no_torch():
    code = "import sys, torchfrac.output.reproduction\nassert 'torch' not in sys.modules\n"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=False,
                       env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert r.returncode == 0, r.stderr


def test_report_archives_the_runs_there_and_writes_the_document_from_the_archive(tmp_path):
    runs, doc, archive = tmp_path / "runs", tmp_path / "docs" / "reproduction.md", tmp_path / "archive"
    job = runs / "f_one_small" / "base" / "job0"
    job.mkdir(parents=True)
    attrs = {"geometry": "treadmill", "H": 40.11, "W": 100.17, "dx": 0.21, "dt": 0.005, "nx": 478, "ny": 192,
             "steps": 120000}
    ds = analyse_run(run([split_straight(1.8, 1), split_straight(2.2, 2)], [1.8, 2.2], [0.29, 0.29], attrs))
    write_netcdf(ds, job / "run.nc")
    (job / "status.json").write_text(json.dumps({"run_status": "completed"}))
    (job / "reproduce.json").write_text(json.dumps({"command": "python -m torchfrac experiment=f_one_small",
                                                    "wall_s": 400.0, "machine": "test CPU, 2 cores"}))
    part = runs / "figS2_small" / "base" / "job0"  # one of the sweep's three heights
    part.mkdir(parents=True)
    write_netcdf(analyse_run(run([straight(1.8, 1)], [1.8], [0.29], {**attrs, "H": 40.11})), part / "run.nc")
    (part / "status.json").write_text(json.dumps({"run_status": "completed"}))
    cmd = [sys.executable, str(ROOT / "scripts" / "studies" / "reproduce.py"), "--small", "--report", "--claims", "strain",
           "f_one", "lefm", "lambda_H", "a_lambda", "--checks", "dt4", "seeds", "--runs", str(runs), "--archive", str(archive),
           "--doc", str(doc)]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=300, check=False, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    first = doc.read_text()
    series = archive / "f_one_small" / "base" / "job0" / "series.nc"
    with xr.open_dataset(series) as kept:
        assert "snapshot_time" not in kept.dims and "x" not in kept.dims
        assert "archived the series" in kept.attrs["history"]
    assert json.loads((series.parent / "reproduce.json").read_text())["wall_s"] == 400.0
    shutil.rmtree(runs)  # a later session on a new checkout: only the archive (kept in git) is left
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=300, check=False, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    text = doc.read_text()
    assert text.splitlines()[4:] == first.splitlines()[4:]
    assert "3.607 % at G0/Gamma0 = 2.6" in text and "8.875 % at G0/Gamma0 = 3" in text  # H = 300.09 xi
    rows = {line.split(" | ")[0].lstrip("| "): line for line in text.splitlines() if line.startswith("| ")}
    assert rows["background strain for G0/Gamma0 = 2.6 (ell0/xi 0.29) and 3.0 (1.45)"].split(" | ")[3] == "agrees"
    f_one = rows["f = 1 model"].split(" | ")
    assert f_one[2].startswith("f = 1: split_v G0/Gamma0 1.8") and f_one[4].strip(" |") == "not run"
    assert rows["linear-elastic control"].split(" | ")[3] == "not run"
    assert f_one[5].strip(" |") == "-"  # the seed ensemble is run only for presets that oscillate
    a_lambda = [x.strip(" |") for x in rows["saturated amplitude against wavelength"].split(" | ")]
    assert a_lambda[3:6] == ["not run"] * 3  # full size: figS2's numerics checks are listed, none run
    assert a_lambda[6:] == ["no run of fig2, fig3a, figS2", "not run", "dt2: not run; w150: not run; fine: not run"]
    assert text.count("- Measured (seeds):") == 1 and "Not run yet: fig2_small_fine/base/job0, " \
        "fig2_small_fine/dt4/job0, fig2_small_fine/seeds/job0" in text
    assert "test CPU, 2 cores" in text and "400 s wall" in text and "Not run yet: f_one_small/dt4/job0" in text
    assert "`f_one`: 1 x 6.1M nodes" in text and "Measured (dt4): no run of f_one_small -> **not run**" in text
    assert "H = 40.11, W = 100.17 xi, Delta = 0.21 xi, dt = 0.005 tau, 2 member(s) of 92k nodes" in text
    assert (doc.parent / "reproduction" / "f_one.png").is_file()
    lambda_h = rows["lambda independent of H (fourfold change)"].split(" | ")
    assert lambda_h[3] == "not shown (1 of 3 jobs)" and lambda_h[4].strip(" |") == "not run"
    assert "- Measured (base (1 of 3 jobs)): a crack oscillates at none of H = 40.11 xi" in text
    assert "Not run yet: figS2_small/base/job1, figS2_small/base/job2, figS2_small/dt4/job0" in text
    assert "- What it needs: oscillations at H a factor 4 apart" in text  # lambda_H: not shown here
    assert text.count("- What it needs:") == 1  # f_one and lefm are measured by their small presets


def test_a_claim_the_small_presets_cannot_show_says_what_would():
    for c in paper_claims():
        if c.key in ("vc_029", "vc_145", "lambda_gamma", "lambda_H"):
            assert c.full[0] in c.needs and "H = 300 xi" in c.needs or "figS2" in c.needs, c.key


CAMPAIGN_ATTRS = {"geometry": "treadmill", "H": 106.05, "W": 298.83, "tip_window": 0.5, "dx": 0.21, "dt": 0.005,
                  "nx": 1424, "ny": 506, "steps": 800000}


# a griffith run of 2 tau sampled every 0.25 and checkpointed every 0.5: run_job's resume logic on a real run
def load_campaign():
    """scripts/studies/campaign.py as reproduce.py imports it (its sibling, one module: a patch of it reaches
    reproduce.py's runs too)."""
    load_script("reproduce")
    return sys.modules["campaign"]


TINY = ("load.G0_over_Gamma0=1.5", "time.t_end=2", "output.interval=0.25", "output.checkpoint_interval=0.5",
        "output.plot=false", "output.progress=false")


def _campaign_run(directory: Path, t_end: float, upto: int | None, status: str) -> None:
    """A synthetic full-size figS2 run in ``directory``: a straight crack sampled to index ``upto``, its config
    saying t_end, its status.json ``status``."""
    from test_figures import T

    n = T.size if upto is None else upto
    tr = {k: v[:n] for k, v in straight(1.8, 0).items()}
    tr["surface_energy"] = np.full(n, 1.05 * GAMMA0_OVER_ECXI * 0.5 * 298.83)  # one band along the window's crack
    ds = analyse_run(run([tr], [1.8], [0.29], {**CAMPAIGN_ATTRS, "config": f"time:\n  t_end: {t_end}\n"},
                         time=T[:n]))
    directory.mkdir(parents=True, exist_ok=True)
    write_netcdf(ds, directory / "run.nc")
    (directory / "status.json").write_text(json.dumps({"run_status": status}))
    (directory / "reproduce.json").write_text(json.dumps({"command": "python -m torchfrac experiment=figS2",
                                                          "wall_s": 3600.0, "machine": "test CPU, 2 cores"}))


def test_the_full_side_keeps_one_job_per_archived_directory(tmp_path):
    """figS2's job 1 runs to its own end in the campaign; its archive is the campaign's job, not a second job of
    the preset's sweep at the preset's end."""
    rep = load_script("reproduce")
    camp = load_campaign()
    _campaign_run(tmp_path / "figS2" / "base" / "job1", 6000.0, None, "completed")
    (tmp_path / "figS2" / "base" / "job1" / "run.nc").rename(tmp_path / "figS2" / "base" / "job1" / "series.nc")
    side = rep.full_side([c for c in rep.paper_claims() if "figS2" in c.full], tmp_path)
    named = [j for j in side.jobs if j.directory(tmp_path) == tmp_path / "figS2" / "base" / "job1"]
    assert named == [camp.campaign()[2]] and named[0].t_end == camp.FIGS2_H212_T_END


def test_a_complete_full_size_run_with_an_event_gets_a_check_from_its_kept_checkpoint_ahead_of_it(tmp_path):
    """fig4a's ell0/xi = 0.58 member archived complete with a split: the campaign adds its dt/2 check from the
    kept checkpoint ahead of the split (lead 150 tau, every 250) to 400 tau past it, right after its base run (ahead
    of the jobs after it, also one in progress); a straight member, a partial archive and a job with a check already
    get none."""
    from torchfrac.config import compose

    rep = load_script("reproduce")
    camp = load_campaign()
    archive = tmp_path / "archive"
    jobs = list(camp.campaign())
    by_name = {f"{j.preset}/{j.variant}/{j.name}": j for j in jobs}
    for name, split, complete in (("fig4a/base/job0-ell0.58", True, True), ("fig4a/base/job0-ell1.45", False, True),
                                  ("fig4a/base/job0-ell2.9", True, False), ("fig4a/base/job0-ell0.15", True, True)):
        ds = strip([split_straight(2.6, 1, fork=1000) if split else straight(2.6, 2)], [2.6], [0.58])
        ds = ds.assign_coords(time=ds["time"].values * 3000.0 / float(ds["time"].values[-1]))  # a 3000 tau run
        ds["split_time"] = ("member", [float(ds["time"].values[1000]) if split else np.nan], {"units": "tau"})
        d = by_name[name].directory(archive)
        d.mkdir(parents=True)
        write_netcdf(ds, d / "series.nc")
        end = camp.job_t_end(by_name[name])  # the job's own end (fig4a ell0/xi = 0.58: 4000 tau)
        (d / "reproduce.json").write_text(json.dumps({"complete": complete, "t": end, "t_end": end}))
    t_split = float(ds["time"].values[1000])
    checks = camp.event_checks(jobs, archive)
    assert [f"{j.preset}/{j.variant}/{j.name}" for j in checks] == ["fig4a/dt2/job0-ell0.58"]
    (check,) = checks
    unkept = [dataclasses.replace(j, keep=None) if j.name == "job0-ell0.58" else j for j in jobs]
    assert camp.event_checks(unkept, archive) == []  # no kept checkpoints, nothing to start from
    assert check.start == math.floor((t_split - 150.0) / 250.0) * 250.0 > 0
    assert check.t_end == min(3000.0, math.ceil((t_split + 400.0) / 50.0) * 50.0) and check.keep is None
    cfg = compose(["experiment=fig4a", *camp.overrides(check)])
    assert cfg.time.dt == 0.0025 and cfg.time.phi_keep == 0 and cfg.material.ell0_over_xi == 0.58
    assert check.start_checkpoints(tmp_path)[0] == (tmp_path / "fig4a" / "base" / "job0-ell0.58.checkpoints"
                                                    / f"checkpoint-t{check.start:g}.pt")
    names = [f"{j.preset}/{j.variant}/{j.name}" for j in camp.campaign_jobs(archive)]
    assert names.index("fig4a/dt2/job0-ell0.58") == names.index("fig4a/base/job0-ell0.58") + 1
    assert names.index("fig4a/dt2/job0-ell0.58") + 1 == names.index("fig4a/base/job0-ell1.45")
    assert names.index("fig4a/dt2/job0-ell0.15") + 1 == names.index("fig4a/w150/job0-ell0.58")
    assert names.count("fig4a/dt2/job0-ell0.58") == 1
    started = by_name["fig3a/dt2/job0-G2.6"].directory(archive)  # a split check in progress goes on after it
    started.mkdir(parents=True)
    write_netcdf(ds, started / "series.nc")
    (started / "reproduce.json").write_text(json.dumps({"complete": False, "t": 2000.0, "t_end": 3000.0}))
    names = [f"{j.preset}/{j.variant}/{j.name}" for j in camp.campaign_jobs(archive)]
    assert names.index("fig4a/dt2/job0-ell0.58") == names.index("fig4a/base/job0-ell0.58") + 1
    assert names.index("fig4a/dt2/job0-ell0.58") < names.index("fig3a/dt2/job0-G2.6")
    side = rep.full_side([next(c for c in paper_claims() if c.key == "lambda_gamma")], archive)
    assert check in side.jobs


def test_a_stopped_run_is_archived_as_far_as_it_got_and_replaced_only_by_a_longer_or_complete_one(tmp_path):
    rep = load_script("reproduce")
    camp = load_campaign()
    runs, archive, doc = tmp_path / "runs", tmp_path / "archive", tmp_path / "docs" / "reproduction.md"
    job = camp.campaign()[0]
    src, dst = job.directory(runs), job.directory(archive)
    T_END = camp.job_t_end(job)
    _campaign_run(src, T_END, 1200, "interrupted by SIGTERM")
    assert camp.archive_job(job, runs, archive) == "partial"
    info = json.loads((dst / "reproduce.json").read_text())
    t1 = info["t"]
    assert not info["complete"] and info["t_end"] == T_END and info["wall_s"] == 3600.0
    with xr.open_dataset(dst / "series.nc") as kept:
        assert kept.sizes["time"] == 1200 and "series so far" in kept.attrs["history"]
    assert camp.reach_text(info) == f"to {t1:.0f} of {T_END:.0f} tau"
    # the job was resumed on a new machine from the start: its shorter run does not replace the archive
    _campaign_run(src, T_END, 600, "interrupted by SIGTERM")
    assert camp.archive_job(job, runs, archive) == "partial"
    assert json.loads((dst / "reproduce.json").read_text())["t"] == t1
    started = "the base run rerun from t = 0 to 1482 tau on this machine (7000 s wall on test CPU, 2 cores), ..."
    replaces = "a restart from t = 0: identical to the archive it replaced (to 900 tau, ...) over 450 samples"
    (dst / "reproduce.json").write_text(json.dumps({**json.loads((dst / "reproduce.json").read_text()),
                                                    "start": started, "replaces": replaces}))  # where a run's
    # start came from; what it says of the archive its restart replaced
    kink = archive / "figS2" / "kink" / "job0" / "sponge"  # scripts/studies/kink.py --archive
    kink.mkdir(parents=True)
    (kink / "kink.json").write_text(json.dumps({
        "offset_xi": 0.5, "sponge": True, "run_for_tau": 600.0, "window_xi": 26.5, "members": [
            {"t_kick": 1526.0, "d_kick": 370.5, "offset": 0.204, "kick_window": 0.157, "initial": 0.0052,
             "final": 0.0031, "windows": 5, "drop": 30.4, "rate": -6e-4, "rate_err": 9.5e-3, "verdict": "decays",
             "regime": "straight", "v_end": 0.93}]}))
    check = archive / "figS2" / "checks" / "job0-dt4-from-t4000"  # a check from a checkpoint, kept by hand
    check.mkdir(parents=True)
    (check / "reproduce.json").write_text(json.dumps({
        "command": "python -m torchfrac experiment=figS2 time.dt=0.00125", "what": "dt/4 from t = 4000 tau",
        "result": "tip_y within 0.0084 xi of the base run", "wall_s": 2785, "machine": "test CPU, 2 cores"}))
    r = rep.main(["--report", "--claims", "lambda_H", "--checks", "--runs", str(runs), "--archive", str(archive),
                  "--doc", str(doc)])
    assert r == 0
    text = doc.read_text()
    row = next(line for line in text.splitlines() if line.startswith("| lambda independent of H")).split(" | ")
    assert row[4].startswith("no oscillating") or row[4]  # the full-size measured column
    assert row[5].strip(" |") == f"not shown (1 of 2 jobs; to {t1:.0f} of {T_END:.0f} tau)"
    assert "- Full-size run `figS2/base/job0`: `python -m torchfrac experiment=figS2`" in text
    assert f"to {t1:.0f} of {T_END:.0f} tau, " in text and "cell-updates/s" in text
    assert f"cell-updates/s; started from {started}; {replaces}" in text
    assert "  - G0/Gamma0 1.8, ell0/xi 0.29: straight; v(d) = " in text and "max |energy_error|" in text
    assert "; band 1.05 -> max 1.05 Gamma_0 per unit length, no widening; " in text
    assert "Full size, not run yet: figS2/base/job1, figS2/dt2/job0, figS2/w150/job0, figS2/fine/job0" in text
    assert ("  - Kink study `figS2/kink/job0/sponge`: the path kicked 0.5 xi sideways at t = 1526 tau (d = 370 xi), "
            "sponges on, run on 600 tau: it settled 0.2 xi off its line") in text
    assert "(drop 30.4x; rate -0.0006 +- 0.0095 1/xi): **decays**; straight at 0.930 c_s" in text
    assert ("  - Check `figS2/checks/job0-dt4-from-t4000`: dt/4 from t = 4000 tau: tip_y within 0.0084 xi of the "
            "base run (`python -m torchfrac experiment=figS2 time.dt=0.00125`; 2785 s wall on test CPU, 2 cores)") in text
    # completed: the complete run replaces the partial archive, and the job is done
    _campaign_run(src, T_END, None, "completed")
    assert camp.archive_job(job, runs, archive) == "complete"
    info = json.loads((dst / "reproduce.json").read_text())
    assert info["complete"] and info["t"] > t1
    assert camp.run_job(job, runs, archive, None) == "done before"


def test_a_check_is_compared_with_its_base_run_over_the_span_both_reached(osc):
    """against_base: a partial check that stops before the base run's onset is judged on the base run cut to the
    same span (no onset in either), not against the base run's end; where its path leaves the base's, it says
    when."""
    from torchfrac.output.reproduction import against_base

    osc = osc.isel(member=[0])
    t = osc["time"].values
    onset_t = float(np.interp(float(osc["onset_d"].values[0]), osc["d"].values[0], t))
    assert 0.2 * t[-1] < onset_t < t[-1]
    (whole,) = against_base(osc, osc)
    assert "the paths never part" in whole and f"onset_d {float(osc['onset_d'].values[0]):.0f} xi" in whole
    early = osc.isel(time=t <= 0.5 * onset_t)
    (line,) = against_base(early, osc)
    assert f"t = 0-{t[t <= 0.5 * onset_t][-1]:.0f} tau" in line and "no onset in either" in line
    moved_path = osc.copy(deep=True)
    k = np.flatnonzero(t >= onset_t)[0]
    moved_path["tip_y"].values[0, k:] += 0.3
    (line,) = against_base(moved_path, osc)
    assert f"until the paths part (by 0.1 xi) at t = {t[k]:.0f} tau" in line
    # a check that started from the base run's checkpoint is compared from there on: a difference before it
    # (the base's own series, which the check's run carries) is not the check's
    moved_path["tip_y"].values[0, 3] += 0.5
    (line,) = against_base(moved_path, osc)
    assert f"until the paths part (by 0.1 xi) at t = {t[3]:.0f} tau" in line
    start = float(t[k - 5])
    (line,) = against_base(moved_path, osc, start=start)
    assert f"over t = {start:.0f}-{t[-1]:.0f} tau, from the base run's t = {start:.0f} tau checkpoint" in line
    assert f"until the paths part (by 0.1 xi) at t = {t[k]:.0f} tau" in line
    assert "oscillating (base oscillating)" in line and "split at" not in line
    (line,) = against_base(moved_path, osc, start=float(t[k + 2]))
    assert "the paths more than 0.1 xi apart from its start" in line


def test_a_check_of_a_tip_split_says_when_each_split():
    from torchfrac.output.reproduction import against_base

    runs = []
    for fork in (1000, 1100):
        ds = strip([split_straight(2.6, 1, fork=fork)], [2.6], [0.29])
        ds["split_time"] = ("member", [float(ds["time"].values[fork])], {"units": "tau"})
        runs.append(ds)
    check, base = runs
    (line,) = against_base(check, base)
    assert "tip_split (base tip_split)" in line
    assert f"split at t = {check['split_time'].values[0]:.0f} tau (base {base['split_time'].values[0]:.0f})" in line
    # cut before the base run split, the base's split is not counted
    end = float(base["split_time"].values[0]) - 1.0
    (line,) = against_base(check.isel(time=check["time"].values <= end), base)
    assert "(base straight)" in line and "(base -)" in line


def test_a_partial_check_is_judged_against_the_base_runs_over_its_span(tmp_path, osc):
    """A full-size check stopped before the base run's onset (no v_c yet) is *same* against the base run cut to
    its span; against the base run's end it would read **moves**. figS2 (ell0/xi = 0.29) counts for v_c."""
    from torchfrac.analysis import analyse_until

    rep = load_script("reproduce")
    one = osc.isel(member=[0])
    assert float(one["ell0_over_xi"].values[0]) == 0.29 and np.isfinite(one["v_c"].values[0])
    t = one["time"].values
    t_stop = 0.5 * float(np.interp(float(one["onset_d"].values[0]), one["d"].values[0], t))
    for variant, ds, info in (("base", one, {"complete": True}),
                              ("dt2", analyse_until(one, t_stop), {"complete": False, "t": t_stop, "t_end": t[-1]})):
        d = tmp_path / "figS2" / variant / "job0"
        d.mkdir(parents=True)
        write_netcdf(ds, d / "series.nc")
        (d / "reproduce.json").write_text(json.dumps({**info, "command": "python -m torchfrac experiment=figS2"}))
    claim = next(c for c in paper_claims() if c.key == "vc_029")
    side = rep.full_side([claim], tmp_path)
    _, results, shares = rep.side_results([claim], side, tmp_path)
    r = results["vc_029"]
    assert r["base"].verdict in ("agrees", "disagrees") and r["dt2"].verdict == "not shown"
    assert r["base-for-dt2"].verdict == "not shown" and moved(claim, r["base"], r["dt2"])
    marks = dict(zip(side.checks, rep.check_marks(claim, side, results, shares), strict=True))
    # the campaign's other dt/2 check of a v_c preset (fig3a's split, from a checkpoint) is not archived here
    assert len([j for j in side.jobs if j.variant == "dt2" and j.preset in side.presets(claim)]) == 2
    assert marks["dt2"] == f"same (1 of 2 jobs; to {t_stop:.0f} of {t[-1]:.0f} tau)"


def test_energy_drift_is_the_identitys_change_per_unit_advance_against_G0():
    """A run whose energy identity loses 0.02 G0 per unit crack advance (with energy entering the treadmill and
    ramp work that the identity books) reads -2 %; a crack that did not move reads NaN."""
    from torchfrac.output.reproduction import energy_drift

    d = np.linspace(0.0, 500.0, 51)
    G0 = 1.8
    treadmill = 3.0 * d
    ramp = np.full_like(d, 10.0)
    total = 800.0 + ramp + treadmill - 0.02 * G0 * GAMMA0_OVER_ECXI * d
    total[-1] = np.nan  # the last sample lost: the last finite one counts
    assert energy_drift(total, ramp, treadmill, d, G0) == pytest.approx(-0.02)
    assert math.isnan(energy_drift(total, ramp, treadmill, np.zeros_like(d), G0))


def test_figS2s_saturated_oscillation_counts_for_the_full_size_amplitude_row(tmp_path, osc):
    """The paper states lambda/A ~ 10 for Fig. 2's crack; at full size any saturated oscillation of the
    ell0/xi = 0.29 strips (figS2, fig3a, fig2) measures it, so an archived figS2 run fills the row."""
    rep = load_script("reproduce")
    one = osc.isel(member=[0])
    lam, amp = float(one["wavelength_sat"].values[0]), float(one["amplitude_sat"].values[0])
    assert np.isfinite(lam) and amp > 0
    d = tmp_path / "figS2" / "base" / "job0"
    d.mkdir(parents=True)
    write_netcdf(one, d / "series.nc")
    (d / "reproduce.json").write_text(json.dumps({"complete": True, "command": "python -m torchfrac experiment=figS2"}))
    claim = next(c for c in paper_claims() if c.key == "a_lambda")
    _, results, _ = rep.side_results([claim], rep.full_side([claim], tmp_path), tmp_path)
    r = results["a_lambda"]["base"]
    assert r.number == pytest.approx(lam / amp)
    assert r.verdict == ("agrees" if 5.0 <= lam / amp <= 20.0 else "disagrees")
    assert f"lambda = {lam:.1f}" in r.value


def test_a_check_is_judged_against_the_base_runs_of_its_own_jobs(tmp_path, osc):
    """Run 1's dt/2 check (figS2 job0, straight here) is compared with run 1 alone: run 3 (job1), which
    oscillates and has no dt/2 counterpart, must not make the check read **moves** for v_c."""
    rep = load_script("reproduce")
    for variant in ("base", "dt2"):
        d = tmp_path / "figS2" / variant / "job0"
        _campaign_run(d, 6000.0, None, "completed")
        (d / "run.nc").rename(d / "series.nc")
        (d / "reproduce.json").write_text(json.dumps({"complete": True, "command": "python -m torchfrac"}))
    d = tmp_path / "figS2" / "base" / "job1"
    d.mkdir(parents=True)
    write_netcdf(osc.isel(member=[0]), d / "series.nc")
    (d / "reproduce.json").write_text(json.dumps({"complete": True, "command": "python -m torchfrac"}))
    claim = next(c for c in paper_claims() if c.key == "vc_029")
    side = rep.full_side([claim], tmp_path)
    _, results, shares = rep.side_results([claim], side, tmp_path)
    r = results["vc_029"]
    assert r["base"].verdict in ("agrees", "disagrees") and r["dt2"].verdict == "not shown"
    assert r["base-for-dt2"].verdict == "not shown"
    marks = dict(zip(side.checks, rep.check_marks(claim, side, results, shares), strict=True))
    assert marks["dt2"] == "same (1 of 2 jobs)" and marks["fine"].startswith("not run")


def test_wavelengths_too_ragged_to_test_ten_percent_do_not_decide_lambda_against_H(osc):
    """Two heights whose lambda_sat differ by 30 % disagree when each is known to 2 %, agree when the difference
    lies within 10 % plus their spreads, and cannot decide the claim (*not shown*) when those spreads together
    exceed 10 % (run 3's first cycles: 24.6 +- 13.5 xi against run 1's 18.3 +- 2.6)."""
    def at(H, lam, std):
        ds = osc.isel(member=[0]).copy()
        ds["wavelength_sat"] = ("member", [lam])
        ds["wavelength_sat_std"] = ("member", [std])
        ds.attrs = {**ds.attrs, "H": H}
        return ds

    def judge(a, b):
        return measure_lambda_H(members([at(106.05, *a), at(211.89, *b)]))

    assert judge((18.0, 0.36), (24.0, 0.48)).verdict == "disagrees"
    assert judge((18.0, 0.3), (19.9, 0.3)).verdict == "agrees"
    assert judge((18.0, 1.0), (21.0, 1.2)).verdict == "agrees"  # 16 % apart, within 10 % + 7.6 %
    ragged = judge((18.3, 2.6), (24.6, 13.5))
    assert ragged.verdict == "not shown" and "exceed the 10 %" in ragged.value
    unknown = judge((18.0, float("nan")), (18.5, 0.3))
    assert unknown.verdict == "not shown" and "not recorded" in unknown.value


def test_a_full_size_run_line_gives_what_the_crack_takes_and_gamma_at_the_onset_two_ways():
    """run_summary on a synthetic treadmill run: a straight member at a steady speed whose window still gains
    1 Gamma_0 of T + U per unit advance is 'speed steady but not its fields', with its take (band +
    dissipation), never 'Gamma(v_ss) = G0'; an oscillating member gives Gamma(v_c) as J at the onset and as the
    take over the 100 tau before it; each line says how the path's own wiggle grew."""
    from test_figures import oscillating, run, straight

    from torchfrac.analysis import analyse_run
    from torchfrac.derived import GAMMA0_OVER_ECXI
    from torchfrac.output.reproduction import run_summary

    W, tip_window = 300.0, 0.5
    tracks = [straight(1.5, 0), oscillating(1.7, 0.58, 1)]
    for tr, F, D, band in zip(tracks, (1.0, 0.2), (0.11, 0.15), (1.07, 1.12), strict=True):
        d = tr["d"]
        tr["dissipated_energy"] = D * GAMMA0_OVER_ECXI * d
        tr["kinetic_energy"] = 0.3 * F * GAMMA0_OVER_ECXI * d
        tr["elastic_energy"] = 100.0 + 0.7 * F * GAMMA0_OVER_ECXI * d
        tr["surface_energy"] = np.full(d.size, band * GAMMA0_OVER_ECXI * tip_window * W)
        tr["treadmill_energy"] = (D + F) * GAMMA0_OVER_ECXI * d
        tr["v"] = np.where(np.arange(d.size) > d.size // 2, 0.95, tr["v"]) if tr is tracks[0] else tr["v"]
    ds = analyse_run(run(tracks, [2.6, 2.6], [2.9, 0.58], {"geometry": "treadmill", "H": 300.0, "W": W,
                                                           "tip_window": tip_window, "dx": 0.21}))
    flat, wavy = run_summary(ds)
    assert "speed steady at 0.95 c_s but not its fields (the window's T + U grows by 1 Gamma_0 per unit advance)" \
        in flat, flat
    assert "the crack takes 1.18 Gamma_0 per unit advance (band 1.07, dissipation 0.11) of G0 = 2.6" in flat, flat
    assert "Gamma(v_ss) = G0" not in flat and "Gamma(v_c)" not in flat
    assert "oscillating" in wavy and "Gamma(v_c): J-integral G 1.7 Gamma_0 at the onset, the crack takes 1.27 " \
        "over the 100 tau before it" in wavy, wavy
    # the path's own wiggle: the straight member's stays at its level, the oscillating one's rises out of it
    assert "its own wiggle (the largest |tip_y - line| per 26.5 xi of crack) 0.073 xi early, never 10x that" in flat
    assert "10x that from d = 146 xi, 2.1 xi in its last window" in wavy, wavy


def test_a_checks_rate_counts_its_own_steps_from_its_start():
    """A check that began from its base run's checkpoint at t = 3000 tau carries the base run's series before it,
    but its wall time is its own: its cell-updates/s count the steps from 3000 on (at its own dt)."""
    rep = load_script("reproduce")
    ds = xr.Dataset(coords={"time": np.linspace(0.0, 3700.0, 38), "member": [0]},
                    attrs={"nx": 1430, "ny": 1430, "dt": 0.0025})
    info = {"wall_s": 5000.0}
    assert rep.run_rate(ds, info, 3000.0) == pytest.approx(1430 * 1430 * 700.0 / 0.0025 / 5000.0)
    assert rep.run_rate(ds, info) == pytest.approx(1430 * 1430 * 3700.0 / 0.0025 / 5000.0)
