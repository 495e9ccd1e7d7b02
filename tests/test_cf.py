"""The files a run writes pass the IOOS compliance-checker's CF-1.10 test: run.nc, its two partial streams (the
series and the snapshots file) and a collected sweep. Skipped without compliance-checker, required under CI
(it is in the test extra; tests/helpers.py, require_or_skip).

One finding is left, and argued in docs/output.md ("Output: the NetCDF schema"): the checker wants the coordinate
of a dimension named ``time`` to have standard_name ``time``, which CF ties to calendar units (``<unit> since
<epoch>``). torchfrac's time is dimensionless (in units of tau), not a date; calendar units would make
xarray decode it as dates, and renaming the dimension would change every file's variables.
"""

import json
import re
import warnings

import pytest
import xarray as xr
from helpers import import_compliance_checker

import torchfrac
from torchfrac.output.collect import collect
from torchfrac.output.stream import RunStreams
from torchfrac.units import SCALE_ATTR, SCALES

pytestmark = pytest.mark.xdist_group("cf_checker")  # one worker runs the runs for every file

TINY = {"geometry": {"H": 4.41, "W": 8.4, "end_margin": 1.0}, "time": {"t_end": 1.5}, "init": {"start": "released"},
        "output": {"interval": 0.5, "progress": False, "plot": False, "snapshot_times": [0.5]}}

ARGUED = (re.compile(r"Coordinate variable 'time' should have standard_name='time', found: 'None'"),)
"""The checker's findings docs/output.md argues (module doc); every other one fails the test."""


@pytest.fixture(scope="module", autouse=True)
def runner():
    """compliance_checker.runner with its checkers loaded; the tests skip (or fail under CI) before any run
    when it is missing."""
    runner = import_compliance_checker()
    with warnings.catch_warnings():  # its IOOS SOS checkers, loaded with the others, are deprecated
        warnings.simplefilter("ignore", DeprecationWarning)
        runner.CheckSuite.load_all_available_checkers()
    return runner


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    """{kind: path} of run.nc (with snapshots), its series and snapshot streams (kept) and a sweep of two runs
    that differ in two config keys (collected, with their member coordinates)."""
    root = tmp_path_factory.mktemp("cf")
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(RunStreams, "remove", RunStreams.close)  # keep the streams beside run.nc
        torchfrac.simulate(TINY, path=root / "a" / "run.nc")
    torchfrac.simulate({**TINY, "noise": {"amplitude": 0.01}, "time": {"t_end": 2.0}}, path=root / "b" / "run.nc")
    collect([root / "a", root / "b"], root / "sweep.nc")
    return {"run.nc": root / "a" / "run.nc", "series stream": root / "a" / "run.partial.nc",
            "snapshots stream": root / "a" / "run.snapshots.partial.nc", "collected sweep": root / "sweep.nc"}


def _messages(result: dict) -> list[str]:
    return [*result.get("msgs", []), *(m for child in result.get("children", []) for m in _messages(child))]


def cf_findings(runner, path, tmp_path) -> list[str]:
    """Every message of the compliance-checker's cf:1.10 test on ``path`` (all priorities)."""
    report = tmp_path / "cf.json"
    runner.ComplianceChecker.run_checker(str(path), ["cf:1.10"], 0, "strict", output_filename=str(report),
                                         output_format="json")
    result = json.loads(report.read_text())["cf:1.10"]
    return [m for key in ("high_priorities", "medium_priorities", "low_priorities")
            for r in result.get(key, []) for m in _messages(r)]


@pytest.mark.parametrize("kind", ["run.nc", "series stream", "snapshots stream", "collected sweep"])
def test_the_cf_checker_finds_nothing_but_the_argued_time_coordinate(runner, written, tmp_path, kind):
    path = written[kind]
    with xr.open_dataset(path, decode_times=False) as ds:
        if kind == "snapshots stream":
            assert "phi" in ds and "snapshot_time" in ds.dims
        if kind == "collected sweep":
            assert {"noise_amplitude", "time_t_end", "run_file", "phi"} <= set(ds.variables)
            assert ds.time_t_end.attrs[SCALE_ATTR] == "tau"
        scaled = {name for name, var in ds.variables.items() if SCALE_ATTR in var.attrs}
        assert scaled >= {"x", "y", "snapshot_time"} & set(ds.variables) and scaled >= {"tip_x", "time"} & set(
            ds.variables), "the scales are named"
        for name, var in ds.variables.items():
            assert var.attrs.get("units", "1") == "1", name
            assert SCALE_ATTR not in var.attrs or var.attrs[SCALE_ATTR] in SCALES, name
    findings = cf_findings(runner, path, tmp_path)
    left = [m for m in findings if not any(p.fullmatch(m) for p in ARGUED)]
    assert not left, f"{kind}: {len(left)} CF finding(s) beyond the argued one: {left}"
    assert not any("UDUNITS" in m for m in findings)


def test_the_checker_rejected_the_scales_as_units(runner, written, tmp_path):
    """What the test guards against: with the scale in units (as torchfrac wrote them before), the checker
    rejects them ("mu" it takes, as a milli atomic mass unit)."""
    ds = xr.open_dataset(written["run.nc"], decode_times=False).load()
    for var in ds.variables.values():
        if SCALE_ATTR in var.attrs:
            var.attrs["units"] = var.attrs.pop(SCALE_ATTR)
    before = tmp_path / "before.nc"
    ds.to_netcdf(before)
    findings = cf_findings(runner, before, tmp_path)
    rejected = {m.split('"')[1] for m in findings if "not recognized by UDUNITS" in m}
    assert {"xi", "tau", "c_s", "e_c xi^2", "Gamma_0"} <= rejected
