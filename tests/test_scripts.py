"""Smoke tests of the study scripts (scripts/dt_scan.py) on a tiny strip."""

from helpers import load_script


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
