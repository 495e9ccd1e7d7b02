"""A wheel install works outside the repository: conf/ ships in the wheel and a job runs from elsewhere."""

import importlib.metadata
import os
import subprocess
import sys
import sysconfig
import tomllib
from pathlib import Path

from helpers import require_or_skip

REPO = Path(__file__).resolve().parent.parent
TINY = ["geometry.H=4.41", "geometry.W=8.4", "geometry.end_margin=1", "time.t_end=1", "output.interval=0.5",
        "init.start=released", "output.plot=false", "output.progress=false"]


def test_every_package_is_listed_in_pyproject():
    """pyproject.toml names its packages (conf/ is mapped in): a new subpackage must be added there."""
    listed = set(tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    found = {".".join(p.parent.relative_to(REPO).parts) for p in (REPO / "torchfrac").rglob("__init__.py")}
    assert listed == found | {"torchfrac.conf"}


def _setuptools_builds_wheels() -> bool:
    try:
        major, minor = (int(x) for x in importlib.metadata.version("setuptools").split(".")[:2])
    except (importlib.metadata.PackageNotFoundError, ValueError):
        return False
    return (major, minor) >= (70, 1)


def _sh(args, **kw):
    r = subprocess.run(args, capture_output=True, text=True, timeout=300, check=False, **kw)
    assert r.returncode == 0, f"{args}\n{r.stdout}\n{r.stderr}"
    return r


def test_wheel_installs_in_a_fresh_venv_and_runs_a_job_from_another_directory(tmp_path):
    # setuptools >= 70.1 (test extra) builds wheels itself, without the wheel package or the network
    require_or_skip(_setuptools_builds_wheels(), "setuptools >= 70.1 (test extra)")
    _sh([sys.executable, "-m", "pip", "wheel", str(REPO), "--no-deps", "--no-build-isolation", "-q",
         "-w", str(tmp_path / "dist")], cwd=tmp_path)
    wheel = next((tmp_path / "dist").glob("torchfrac-*.whl"))
    venv = tmp_path / "venv"
    _sh([sys.executable, "-m", "venv", "--without-pip", str(venv)])
    py = venv / "bin" / "python"
    _sh([sys.executable, "-m", "pip", "--python", str(py), "install", "-q", "--no-deps", str(wheel)])
    # the dependencies (torch, hydra, xarray, ...) from this environment, appended after the venv's own
    # site-packages; a plain path line in a .pth runs none of that directory's .pth files, so this
    # environment's editable torchfrac finder is not installed there
    site = Path(_sh([str(py), "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"]).stdout.strip())
    (site / "deps.pth").write_text(sysconfig.get_path("purelib") + "\n")
    work = tmp_path / "elsewhere"
    work.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    code = "import torchfrac, torchfrac.config as c; print(torchfrac.__file__); print(c.CONF_DIR)"
    where = _sh([str(py), "-c", code], cwd=work, env=env).stdout.split()
    assert all(Path(p).is_relative_to(site / "torchfrac") for p in where), where  # the wheel, not the checkout
    assert (Path(where[1]) / "output" / "default.yaml").is_file()
    _sh([str(venv / "bin" / "torchfrac-run"), *TINY, "hydra.run.dir=out"], cwd=work, env=env)
    assert (work / "out" / "run.nc").stat().st_size > 1000 and (work / "out" / "status.json").exists()
