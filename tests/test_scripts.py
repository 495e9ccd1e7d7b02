"""Smoke tests of the study scripts (scripts/studies/dt_scan.py) on a tiny strip."""

import numpy as np
import xarray as xr
from helpers import load_script
from omegaconf import OmegaConf

from torchfrac.checkpoint import load_checkpoint
from torchfrac.tools import compare as compare_tool
from torchfrac.tools import ensemble as ensemble_tool


def test_dt_scan_runs_tabulates_plots_and_rereads_its_runs(tmp_path, capsys):
    scan = load_script("dt_scan")
    common = ["--dts", "0.01,0.005", "--ell0", "0.29", "--G", "2,4", "--interval", "0.5", "--d-min", "0.5",
              "--override", "geometry.H=4.41", "--override", "geometry.W=8.4", "--override", "geometry.end_margin=1",
              "--override", "time.t_end=3", "--work", str(tmp_path / "runs")]
    assert scan.main([*common, "--table", str(tmp_path / "t.md"), "--plot", str(tmp_path / "p.png")]) == 0
    table = (tmp_path / "t.md").read_text()
    rows = [line for line in table.splitlines() if line.startswith("| 0.29 |")]
    assert len(rows) == 2 and all("max dv/v" in r and "(reference)" not in r for r in rows)
    assert (tmp_path / "p.png").stat().st_size > 1000
    capsys.readouterr()
    assert scan.main([*common, "--reuse", "--table", str(tmp_path / "t2.md")]) == 0
    reread = (tmp_path / "t2.md").read_text()
    assert reread.split("\n\n", 1)[1] == table.split("\n\n", 1)[1]  # same table from the saved runs


def test_bench_target_lines_judge_the_issue_targets_from_the_table_rows():
    """bench.py's verdicts (printed after the table, read by a GPU session): best fast path per case."""
    bench = load_script("bench")

    def row(size, B, dev, path, t, floor, cups=1.0, speedup=1.0):
        return {"size": size, "B": B, "dtype": "float32", "device": dev, "path": path, "t": t, "floor": floor,
                "cups": cups, "speedup": speedup}

    rows = [row("2048x2048", 1, "cuda:0", "eager", 10.0, 0.05), row("2048x2048", 1, "cuda:0", "compiled", 1.0, 0.24),
            row("2048x2048", 1, "cuda:0", "triton-fused", 0.5, 0.55),
            row("1430x4286", 1, "cuda:0", "triton-fused", 0.4, 0.5, cups=1.5e10),
            row("2048x2048", 16, "cuda:0", "triton-fused", 7.9, 0.55),
            row("512x512", 1, "cpu", "compiled", 3.6, 0.269, speedup=22.6)]
    lines = bench.target_lines(rows)
    assert any(line.startswith("CUDA 2048^2: triton-fused 55.0 %") and line.endswith(": met") for line in lines)
    assert any("1430x4286: triton-fused 1.5e+10" in line and "NOT met" in line for line in lines)
    assert any(line.startswith("cuda 2048x2048: per-member cost B=16 / B=1 = 0.988") for line in lines)
    assert any(line.startswith("CPU 512^2: compiled 22.6x") and line.endswith("met") for line in lines)


def test_energy_budget_counts_the_dissipation_as_the_stepper_does_and_prints_the_budget(tmp_path, capsys):
    """scripts/studies/energy_budget.py: its per-column dissipation sums to the State's own count; the table prints."""
    from torchfrac.config import to_config
    from torchfrac.simulation import Simulation

    cfg = to_config({"geometry": {"H": 8.19, "W": 12.6, "end_margin": 1.0}, "dtype": "float64",
                     "load": {"G0_over_Gamma0": [2.0, 3.0]}, "init": {"start": "released"}, "time": {"t_end": 2.0},
                     "output": {"interval": 0.5, "progress": False, "plot": False, "path": str(tmp_path / "run.nc")}})
    Simulation.from_config(cfg).run()
    budget = load_script("energy_budget")
    ck = load_checkpoint(tmp_path)
    cfg = OmegaConf.to_container(OmegaConf.create(ck["config_yaml"]), resolve=True)
    cfg["resume"] = str(tmp_path)
    sim = Simulation.from_config(cfg)
    before = sim.state.dissipated.clone()
    per_column = budget.advance_counting(sim, 20)
    grown = (sim.state.dissipated - before).numpy()
    assert (grown > 0).all()
    np.testing.assert_allclose(per_column.sum(axis=1), grown, rtol=1e-9)
    png = tmp_path / "tip.png"
    assert budget.main([str(tmp_path), "--samples", "2", "--interval", "0.1", "--behind", "4", "--plot", str(png)]) == 0
    assert png.stat().st_size > 10_000
    out = capsys.readouterr().out
    assert out.count("per unit advance: G0 = ") == 2 and "J rectangle L =  4.0 xi" in out and "void quench 0.000" in out


def test_compare_runs_tabulates_each_member_on_the_common_range_and_plots(tmp_path, capsys):
    """`torchfrac compare`: two runs of one member (another dt) judged over the same time range."""
    from torchfrac.config import to_config
    from torchfrac.simulation import Simulation

    for name, dt, t_end in (("a", 0.005, 3.0), ("b", 0.0025, 2.0)):
        cfg = to_config({"geometry": {"H": 8.19, "W": 12.6, "end_margin": 1.0}, "time": {"t_end": t_end, "dt": dt},
                         "load": {"G0_over_Gamma0": [1.5, 2.0]},
                         "output": {"interval": 0.5, "progress": False, "plot": False,
                                    "path": str(tmp_path / name / "run.nc")}})
        Simulation.from_config(cfg).run()
    compare = compare_tool
    png = tmp_path / "c.png"
    assert compare.main([f"A={tmp_path / 'a'}:1", f"B={tmp_path / 'b' / 'run.nc'}:1", "--t0", "0.5", "-o", str(png)]) == 0
    out = capsys.readouterr().out
    assert "regime over t <= 2 tau" in out
    rows = [line for line in out.splitlines() if line.startswith(("| A |", "| B |"))]
    assert len(rows) == 2 and all(len(r.split("|")) == 10 for r in rows)
    assert png.stat().st_size > 1000
    assert compare.main(["no-label"]) == 2


def test_ensemble_counts_regimes_of_a_seed_batch_and_a_merged_solo_run(tmp_path, capsys):
    """`torchfrac ensemble`: a batch over noise seeds 0, 1 and a solo run with seed 2 form one group of three."""
    from torchfrac.config import to_config
    from torchfrac.simulation import Simulation

    for name, seeds in (("batch", [0, 1]), ("solo", 2)):
        cfg = to_config({"geometry": {"H": 8.19, "W": 12.6, "end_margin": 1.0}, "time": {"t_end": 2.0},
                         "load": {"G0_over_Gamma0": 2.0}, "noise": {"seed": seeds},
                         "output": {"interval": 0.5, "progress": False, "plot": False,
                                    "path": str(tmp_path / name / "run.nc")}})
        Simulation.from_config(cfg).run()
    script = ensemble_tool
    nc = tmp_path / "ens.nc"
    assert script.main([str(tmp_path / "batch"), str(tmp_path / "solo" / "run.nc"), "--t1", "1.5",
                        "-o", str(nc)]) == 0
    out = capsys.readouterr().out
    assert "3 members, 1 group(s) over seed, judged on t <= 1.5 tau" in out
    rows = [line.split(" | ") for line in out.splitlines() if " | 3 | " in line]
    assert rows and sum(int(r[5]) for r in rows) == 3
    ens = xr.open_dataset(nc)
    assert int(ens.n_members[0]) == 3 and int(ens["count"].sum()) == 3
    assert script.main([str(tmp_path / "batch"), "--over", "nothing"]) == 2


def test_preset_costs_lists_a_presets_sweep_jobs_and_predicts_a_jobs_wall_time(capsys, monkeypatch):
    costs = load_script("preset_costs")
    assert costs.sweep_jobs("phase_diagram_small_fine") == [["geometry.H=20.1"], ["geometry.H=30.15"]]
    assert costs.sweep_jobs("fig2_small") == [[]]
    tiny = ["geometry.H=4.41", "geometry.W=8.4", "geometry.end_margin=1", "init=released", "time.t_end=40",
            "output.snapshot_interval=null"]
    r = costs.time_job("f_one_small", tiny, 0.5, 1.0)
    assert r["members"] == 2 and r["steps"] == 8000 and r["t_end"] == 40.0
    # start + 0.5 tau warm + 1 tau timed, and the 38.5 tau left at the timed rate
    assert r["wall"] > r["start"] + 38.5 * r["s_per_tau"] and r["cups"] > 0
    assert r["steal"] is None or 0.0 <= r["steal"] <= 1.0
    monkeypatch.setenv("TORCHFRAC_START_CACHE", "1")  # main turns the start memo off: undone after the test
    assert costs.main(["f_one_small", "--warm", "0.5", "--probe", "1", *[f"--override={o}" for o in tiny]]) == 0
    out = capsys.readouterr().out
    row = [line for line in out.splitlines() if line.startswith("| f_one_small |")]
    assert len(row) == 1 and "| 2 x 1k |" in row[0] and "| 40 | 8000 |" in row[0]


def test_the_torchfrac_command_lists_its_tools_without_torch_and_refuses_an_unknown_one():
    import os
    import subprocess
    import sys

    from torchfrac.tools import COMMANDS, main

    code = "import sys\nfrom torchfrac.tools import main\nassert main(['--help']) == 0\nassert 'torch' not in sys.modules\n"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=False,
                       env={**os.environ})
    assert r.returncode == 0, r.stderr
    assert all(name in r.stdout for name in COMMANDS) and "phase-diagram" in r.stdout
    assert main(["no-such-tool"]) == 2 and main([]) == 2
    r = subprocess.run([sys.executable, "-m", "torchfrac.tools", "collect", "--help"], capture_output=True, text=True,
                       timeout=120, check=False)
    assert r.returncode == 0 and "usage: torchfrac collect" in r.stdout


def test_onset_rule_tabulates_the_onset_under_each_threshold(tmp_path, capsys):
    """scripts/studies/onset_rule.py on a synthetic oscillating run: at the analysis' default rule (0.2 xi, 4
    half-cycles) it finds the run's own onset_d; at a threshold above the path's amplitude, none."""
    from test_figures import treadmill_a

    from torchfrac.output import write_netcdf

    ds = treadmill_a().isel(member=[0])
    write_netcdf(ds, tmp_path / "run.nc")
    rule = load_script("onset_rule")
    assert rule.main([str(tmp_path / "run.nc"), "--amplitudes", "0.2", "50", "--half-cycles", "4",
                      "--table", str(tmp_path / "t.md")]) == 0
    rows = [line for line in (tmp_path / "t.md").read_text().splitlines() if line.startswith(f"| {tmp_path}")]
    assert len(rows) == 2 and capsys.readouterr().out.count("run.nc") == 2
    default, high = (line.split(" | ") for line in rows)
    assert default[4] == f"{float(ds['onset_d'].values[0]):.0f}" and high[4] == "-"


def test_budget_prints_where_a_treadmill_runs_energy_went_and_its_identity_closes(tmp_path, capsys):
    """`torchfrac budget` on a tiny treadmill run: the budget per unit advance in spans and over the tail, with
    the energy identity's residual small against G0 (float64)."""
    import torchfrac
    from torchfrac.simulation import Simulation
    from torchfrac.tools import budget as budget_tool

    cfg = torchfrac.compose(["output.progress=false", "output.plot=false", "output.checkpoint_interval=null",
                             "geometry=treadmill", "geometry.H=10.29", "geometry.W=20.37", "geometry.end_margin=3",
                             "load.G0_over_Gamma0=[1.3,1.6]", "dtype=float64", "time.t_end=20",
                             "output.interval=1", f"output.path={tmp_path / 'run.nc'}"])
    Simulation.from_config(cfg).run()
    assert budget_tool.main([str(tmp_path), "--span", "10"]) == 0
    out = capsys.readouterr().out
    assert "member 1: G0/Gamma0 = 1.6" in out and "field_growth" in out and "J-integral G" in out
    rows = [line.split() for line in out.splitlines() if line.strip().startswith(("0-10", "10-20"))]
    assert len(rows) == 4
    taken, residual = np.array([[float(r[1]), float(r[-1])] for r in rows]).T
    assert (taken > 0.9).all() and (np.abs(residual) < 0.02).all(), rows
    assert budget_tool.main([str(tmp_path / "run.nc"), "--between", "10", "20"]) == 0
    assert "10-20" in capsys.readouterr().out
    assert budget_tool.main([str(tmp_path / "nothing")]) == 2


def test_start_cycles_relaxes_a_presets_start_and_counts_its_v_cycles(tmp_path, capsys, monkeypatch):
    """scripts/studies/start_cycles.py: the preset's start under the overrides, its relaxations of phi and
    V-cycles (those of the u relaxations apart), one line printed; it relaxes (no memo, no start store) and
    leaves the environment as it found it."""
    import os

    from torchfrac import start_file

    study = load_script("start_cycles")
    monkeypatch.setenv(start_file.STORE_ENV, str(tmp_path / "store"))
    before = dict(os.environ)
    row = study.main(["griffith", "geometry.H=13.65", "geometry.W=27.3", "geometry.end_margin=4",
                      "load.G0_over_Gamma0=1.5", "init=preload", "--scratch", str(tmp_path / "scratch")])
    assert dict(os.environ) == before and not (tmp_path / "store").exists()
    assert row["nodes"] == 66 * 131 and row["seconds"] >= 0 and row["converged"]
    assert row["outer"] >= 1 and row["cycles"] > row["outer"] and row["u_cycles"] == row["cycles"] - row["outer"]
    assert 1 <= row["seed_cycles"] <= row["cycles"] and row["seed_residual"] > 0
    out = capsys.readouterr().out
    assert f"{row['nodes']} nodes" in out and f"({row['u_cycles']} in the u relaxations)" in out
    assert f"the first u relaxation {row['seed_cycles']} V-cycles" in out
