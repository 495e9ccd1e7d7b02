"""The start's relaxation saved beside output.path (torchfrac.start_file): a SIGTERM during it stops the run with
its state saved, the same run started again goes on from there to bitwise the uninterrupted start, a finished
start is taken from the file, another start's file is not used, and the CLI exits 143 with the status."""

import json
import signal
import subprocess
import sys

import pytest
import torch

import torchfrac
from torchfrac.errors import StartInterrupted
from torchfrac.simulation import Simulation

# a strip on which the relaxations run multigrid (3 levels), so that they pause after each V-cycle
STRIP = ["geometry.H=13.65", "geometry.W=27.3", "geometry.end_margin=4", "load.G0_over_Gamma0=1.5",
         "time.t_end=0.5", "output.progress=false", "output.plot=false", "output.summary=false"]


def _cfg(tmp_path, name, *extra):
    cfg = torchfrac.compose([*STRIP, *extra])
    cfg.output.path = str(tmp_path / name / "run.nc")
    return cfg


def _sigterm_at(monkeypatch, n):
    """SIGTERM to this process at the n-th call of _vcycle (about 3 per V-cycle on this strip's 3 levels)."""
    import torchfrac.relax as r

    real, calls = r._vcycle, [0]

    def vcycle(*a, **kw):
        calls[0] += 1
        if calls[0] == n:
            signal.raise_signal(signal.SIGTERM)
        return real(*a, **kw)

    monkeypatch.setattr(r, "_vcycle", vcycle)
    return calls


@pytest.mark.parametrize("start,n,stage", [("preload", 3, "initial"), ("preload", 30, "outer"),
                                           ("relaxed", 2, "initial")])
def test_a_start_stopped_by_sigterm_goes_on_from_its_file_to_the_uninterrupted_start(tmp_path, monkeypatch, start, n,
                                                                                       stage):
    monkeypatch.setenv("TORCHFRAC_START_CACHE", "0")
    fresh = Simulation.from_config(_cfg(tmp_path, "fresh", f"init={start}"))
    calls = _sigterm_at(monkeypatch, n)
    cfg = _cfg(tmp_path, "stopped", f"init={start}")
    before = signal.getsignal(signal.SIGTERM)
    with pytest.raises(StartInterrupted) as e:
        Simulation.from_config(cfg)
    assert e.value.signal_name == "SIGTERM" and e.value.path == tmp_path / "stopped" / "start.pt"
    assert signal.getsignal(signal.SIGTERM) is before  # the handler is gone with the relaxation
    saved = torch.load(e.value.path, weights_only=True)
    assert saved["format"] == "torchfrac-start" and saved["carry"]["stage"] == stage, saved["carry"]["stage"]
    calls[0] = -10**9  # no more signals
    again = Simulation.from_config(cfg)
    for f in ("u", "p", "phi"):
        assert torch.equal(getattr(again.state, f), getattr(fresh.state, f)), f
    assert again.relax_info == fresh.relax_info
    assert torch.load(e.value.path, weights_only=True)["carry"]["stage"] == "done"
    again.run(t_end=0.1)  # its first checkpoint supersedes the saved start
    assert (e.value.path.parent / "checkpoint.pt").is_file() and not e.value.path.exists()


def test_a_finished_start_is_taken_from_its_file_and_another_starts_file_is_not(tmp_path, monkeypatch):
    monkeypatch.setenv("TORCHFRAC_START_CACHE", "0")
    cfg = _cfg(tmp_path, "a")
    first = Simulation.from_config(cfg)
    path = tmp_path / "a" / "start.pt"
    key = torch.load(path, weights_only=True)["key"]
    import torchfrac.relax as r

    def no_vcycle(*a, **kw):
        raise AssertionError("relaxed again")

    with monkeypatch.context() as m:
        m.setattr(r, "_vcycle", no_vcycle)
        again = Simulation.from_config(cfg)
        for f in ("u", "phi"):
            assert torch.equal(getattr(again.state, f), getattr(first.state, f)), f
        with pytest.raises(AssertionError, match="relaxed again"):  # another preload: the file is not its start
            Simulation.from_config(_cfg(tmp_path, "a", "load.G0_over_Gamma0=0.5"))
    other = Simulation.from_config(_cfg(tmp_path, "a", "load.G0_over_Gamma0=0.5"))
    assert not torch.equal(other.state.phi, first.state.phi)
    assert torch.load(path, weights_only=True)["key"] != key  # and it replaced the file


def test_the_cli_exits_143_on_sigterm_in_the_relaxation_and_the_same_command_goes_on(tmp_path):
    out = tmp_path / "run"
    args = [*STRIP, f"hydra.run.dir={out}"]
    stop = ("import signal, sys\nimport torchfrac.relax as r\nreal, n = r._vcycle, [0]\n"
            "def v(*a, **k):\n    n[0] += 1\n    if n[0] == 3:\n        signal.raise_signal(signal.SIGTERM)\n"
            "    return real(*a, **k)\nr._vcycle = v\n"
            f"sys.argv = ['torchfrac', *{args!r}]\nfrom torchfrac.cli import main\nmain()\n")
    p = subprocess.run([sys.executable, "-c", stop], check=False, capture_output=True, text=True,
                       timeout=600)
    assert p.returncode == 143, p.stderr[-3000:]
    status = json.loads((out / "status.json").read_text())
    assert status["run_status"] == "interrupted by SIGTERM during the start's relaxation"
    assert status["start"] == str(out / "start.pt") and (out / "start.pt").is_file()
    p = subprocess.run([sys.executable, "-m", "torchfrac", *args], check=False, capture_output=True, text=True,
                       timeout=600)
    assert p.returncode == 0, p.stderr[-3000:]
    assert "going on with the start's relaxation saved in" in (out / "cli.log").read_text()
    assert not (out / "start.pt").exists()
    assert json.loads((out / "status.json").read_text())["run_status"] == "completed"


def test_a_signal_the_relaxation_had_no_pause_to_stop_at_still_stops_the_run_with_the_start_saved(tmp_path):
    """A single-grid relaxation (a small strip) never pauses: a SIGTERM during it is not swallowed. The finished
    relaxation is saved and the stop comes right after it."""
    from torchfrac import start_file

    def one_grid(x, pause=None, carry=None):
        signal.raise_signal(signal.SIGTERM)
        return x * 2, {"cycles": 0}

    path = tmp_path / "start.pt"
    x = torch.ones(3, dtype=torch.float64)
    with pytest.raises(StartInterrupted):
        start_file.relaxation(one_grid, x, path=path)
    saved = torch.load(path, weights_only=True)["carry"]
    assert saved["stage"] == "done" and torch.equal(saved["result"][0], 2 * x)


def test_a_long_relaxation_logs_where_it_stands_and_a_short_one_does_not(tmp_path, monkeypatch, caplog):
    """Between its saves the start's relaxation logs its progress every start_file.PROGRESS_EVERY seconds (the
    relaxations of phi done, V-cycles, the last one's largest phi change, seconds so far): none on this strip
    at the default minute, a line per pause where the interval is zero."""
    import logging

    from torchfrac import start_file

    monkeypatch.setenv("TORCHFRAC_START_CACHE", "0")
    with caplog.at_level(logging.INFO, logger="torchfrac"):
        Simulation.from_config(_cfg(tmp_path, "quiet", "init=preload"))
    assert not [r for r in caplog.messages if r.startswith("init: relaxing the start")]
    caplog.clear()
    monkeypatch.setattr(start_file, "PROGRESS_EVERY", 0.0)
    with caplog.at_level(logging.INFO, logger="torchfrac"):
        Simulation.from_config(_cfg(tmp_path, "noted", "init=preload"))
    lines = [r for r in caplog.messages if r.startswith("init: relaxing the start: ")]
    assert any(" relaxation of u, after " in r for r in lines), lines
    outer = [r for r in lines if "relaxation(s) of phi" in r and "largest phi change" in r]
    assert outer and all(r.endswith(" s so far") for r in lines), lines


def test_runs_with_the_same_start_share_it_through_the_start_store(tmp_path, monkeypatch, caplog):
    """With TORCHFRAC_START_STORE a finished start goes to the store under its key, and another run whose
    relaxation has the same key (here another load above the same preload, G0/Gamma0 = 0.9) takes it from
    there: bitwise the start it would have relaxed itself; a run with another start relaxes its own."""
    import logging

    from torchfrac import start_file

    monkeypatch.setenv("TORCHFRAC_START_CACHE", "0")
    fresh = Simulation.from_config(_cfg(tmp_path, "alone", "init=preload", "load.G0_over_Gamma0=1.8"))
    store = tmp_path / "store"
    monkeypatch.setenv(start_file.STORE_ENV, str(store))
    Simulation.from_config(_cfg(tmp_path, "first", "init=preload"))
    assert len(list(store.glob("*.pt"))) == 1
    with caplog.at_level(logging.INFO, logger="torchfrac"):
        shared = Simulation.from_config(_cfg(tmp_path, "second", "init=preload", "load.G0_over_Gamma0=1.8"))
    assert any("another run's, from the start store" in m for m in caplog.messages), caplog.messages
    for f in ("u", "p", "phi"):
        assert torch.equal(getattr(shared.state, f), getattr(fresh.state, f)), f
    assert shared.relax_info == fresh.relax_info
    Simulation.from_config(_cfg(tmp_path, "other", "init=relaxed"))  # another start: its own, stored beside
    assert len(list(store.glob("*.pt"))) == 2
