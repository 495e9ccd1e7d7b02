"""`torchfrac movie`: a movie of a tiny run's snapshots (GIF always, mp4 where imageio-ffmpeg is installed)."""

import numpy as np
import pytest
import xarray as xr
from helpers import require_or_skip
from PIL import Image

import torchfrac
from torchfrac.output.movie import ffmpeg_exe, movie_frames, write_movie
from torchfrac.tools import movie as movie_tool

TINY = {"geometry": {"H": 4.41, "W": 8.4, "end_margin": 1.0}, "time": {"t_end": 2.0},
        "init": {"start": "released"}, "load": {"G0_over_Gamma0": [1.5, 2.6]},
        "output": {"interval": 0.5, "snapshot_interval": 0.5, "progress": False, "plot": False}}


@pytest.fixture(scope="module")
def run_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("movie") / "run.nc"
    torchfrac.simulate(TINY, path=path)
    return path


def test_gif_has_one_frame_per_snapshot(run_file, tmp_path, capsys):
    n = xr.open_dataset(run_file).sizes["snapshot_time"]
    assert n >= 3
    out = tmp_path / "m.gif"
    assert movie_tool.main([str(run_file), "-o", str(out), "--member", "1"]) == 0
    assert f"{n} frames of member 1" in capsys.readouterr().out
    with Image.open(out) as im:
        assert im.n_frames == n and im.size[0] >= 800


def test_frame_text_has_the_time_speed_and_status_of_the_member(run_file):
    """Member 0 runs at a crack's speed; member 1's tip crosses the 8.4 xi strip at 2-17 c_s (the released
    contour breaking through, not a crack's motion), so its v is NaN (torchfrac.derived.jump_mask) and so is
    the frame's."""
    ds = xr.open_dataset(run_file)
    for member in (0, 1):
        _, info = movie_frames(ds, member)
        assert [f["t"] for f in info] == list(ds.snapshot_time.values)
        last = ds.isel(member=member, time=-1)
        assert info[-1]["v"] == pytest.approx(float(last.v), nan_ok=True)
        assert info[-1]["status"] in ("running", "arrested", "reached_end", "diverged")
    assert np.isfinite(movie_frames(ds, 0)[1][-1]["v"]) and np.isnan(movie_frames(ds, 1)[1][-1]["v"])
    assert info[-1]["status"] == ("running", "arrested", "reached_end", "diverged")[int(last.status)]


def test_mp4_through_imageio_ffmpeg(run_file, tmp_path):
    require_or_skip(ffmpeg_exe() is not None, "imageio-ffmpeg (test extra)")
    out = write_movie(xr.open_dataset(run_file), tmp_path / "m.mp4")
    assert out.read_bytes()[4:8] == b"ftyp" and out.stat().st_size > 1000


def test_bad_member_or_suffix_is_refused(run_file, tmp_path, capsys):
    assert movie_tool.main([str(run_file), "-o", str(tmp_path / "m.gif"), "--member", "5"]) == 2
    assert "member=5" in capsys.readouterr().err
    with pytest.raises(ValueError, match=r"\.mp4 or \.gif"):
        write_movie(xr.open_dataset(run_file), tmp_path / "m.avi")
