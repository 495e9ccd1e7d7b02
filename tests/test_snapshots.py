"""output.snapshot_interval: snapshots at regular times, validated with a message naming the key."""

import numpy as np
import pytest

from torchfrac.config import resolve, snapshot_schedule
from torchfrac.errors import ConfigError
from torchfrac.simulation import Simulation, estimate_sizes

TINY = {"geometry": {"H": 4.41, "W": 8.4, "end_margin": 1.0}, "time": {"t_end": 2.0},
        "init": {"start": "released"}, "output": {"interval": 0.5, "progress": False}}


def test_schedule_merges_listed_times_and_multiples_of_the_interval_once_each():
    assert snapshot_schedule([], None, 3.0) == []
    assert snapshot_schedule([], 1.0, 3.0) == [1.0, 2.0, 3.0]
    assert snapshot_schedule([2.0, 0.5, 9.0], 1.0, 3.0) == [0.5, 1.0, 2.0, 3.0]
    assert snapshot_schedule([], 0.1, 0.3) == pytest.approx([0.1, 0.2, 0.3])


@pytest.mark.parametrize("every", [0.75, 0.25, 0.0, -1.0, float("nan")])
def test_bad_interval_is_refused_naming_the_key(every):
    with pytest.raises(ConfigError, match=r"output\.snapshot_interval"):
        resolve({**TINY, "output": {**TINY["output"], "snapshot_interval": every}})


def test_run_records_a_snapshot_every_interval_without_duplicates():
    out = {**TINY["output"], "snapshot_interval": 1.0, "snapshot_times": [0.7, 1.5]}
    sim = Simulation.from_config({**TINY, "output": out})
    base = estimate_sizes(Simulation.from_config(TINY))
    assert sim.sizes["file_bytes"] - base["file_bytes"] == 4 * sim.sizes["snapshot_bytes"]  # 0.7, 1, 1.5, 2
    ds = sim.run()
    # 0.7 is taken at the next sample, t = 1, together with the interval's snapshot: one frame, not two
    assert list(np.round(ds.snapshot_time.values, 6)) == [1.0, 1.5, 2.0]


def test_a_resume_without_the_old_runs_files_says_which_snapshots_it_cannot_carry(tmp_path, caplog):
    """The old run's files are gone (moved away, as the campaign moves a segment's): the resumed run warns once,
    naming how many snapshots and their times, and its file holds those from the checkpoint on."""
    out = {**TINY["output"], "snapshot_interval": 0.5, "path": str(tmp_path / "a" / "run.nc")}
    Simulation.from_config({**TINY, "output": out}).run(t_end=1.0)
    (tmp_path / "a" / "run.nc").unlink()
    resumed = {**TINY, "output": {**out, "path": str(tmp_path / "b" / "run.nc")}, "resume": str(tmp_path / "a")}
    with caplog.at_level("WARNING", logger="torchfrac"):
        ds = Simulation.from_config(resumed).run()
    assert "the 2 snapshot(s) at t = 0.5-1 tau before the checkpoint were not found" in caplog.text
    assert list(np.round(ds.snapshot_time.values, 6)) == [1.5, 2.0]
