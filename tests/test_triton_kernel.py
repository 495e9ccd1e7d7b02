"""The fused Triton step (torchfrac.kernels.triton_kernel), checked without a GPU.

- In Triton's interpreter (``TRITON_INTERPRET=1``, CPU tensors; the cases
  are in triton_interp_cases.py, run once in a subprocess) one or two steps
  of the kernel give step_fn's State to round-off: several members, bands
  and strips (halo rows and columns), more items than programs (stale
  rings), every boundary, the void quench, both laws and both masses; and
  no scratch address is written and read between the same two barriers.
- Built ahead of time for an H100 (sm_90, no GPU needed): it lowers, with
  the barriers between its stages.

The interpreter runs each block operation in Python (about 0.5 s per chunk
of rows), so the grids are small and the runs one or two steps.
"""

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from helpers import import_triton, strip

import_triton()
HERE = Path(__file__).resolve().parent
# the interpreter's cases run once (a module fixture, about a minute): keep its tests on one xdist worker
pytestmark = [pytest.mark.xdist_group("triton_interp"), pytest.mark.heavy]


@pytest.fixture(scope="module")
def interp():
    """Results of triton_interp_cases.py run under the interpreter."""
    env = {**os.environ, "TRITON_INTERPRET": "1",
           "PYTHONPATH": os.pathsep.join([str(HERE), str(HERE.parent), os.environ.get("PYTHONPATH", "")])}
    res = subprocess.run([sys.executable, str(HERE / "triton_interp_cases.py")], env=env, capture_output=True,
                         text=True, timeout=600, check=False)
    assert res.returncode == 0, res.stderr[-4000:]
    return json.loads(res.stdout.strip().splitlines()[-1])


def test_barriers_separate_every_scratch_write_from_its_reads(interp):
    """Between two barriers (threads run concurrently there on a GPU) no scratch address is both written and
    read, or written twice: the barrier placement has no race, checked on every access of a multi-item step."""
    r = interp["barriers"]
    assert r["epochs"] > 100 and r["reads"] > 2 * r["writes"] > 0, r
    assert r["races"] == 0, r


def test_bands_strips_and_persistent_loop_match_step_fn(interp):
    """Two members in 2 bands x 2 strips (8 items on 3 programs), void quench on: one step as step_fn."""
    r = interp["items"]
    assert r["layout"] == [2, 2, 8, 3]
    assert max(r["err"].values()) < 1e-12, r["err"]
    assert min(r["ddiss"]) > 0  # the step dissipated energy, so the summed dissipation was checked
    assert r["fresh"] and r["input_kept"]


@pytest.mark.parametrize("case", ["neo_hookean-constant-False", "linear-degraded-True",
                                  "neo_hookean-degraded-False"])
def test_laws_and_masses_match_step_fn(interp, case):
    """Each kernel variant (law, mass, quench), one item in chunks of 4 rows: one step as step_fn."""
    r = interp[case]
    assert r["items"] == 1
    assert max(r["err"].values()) < 1e-12, r["err"]


def test_float32_matches_float64_reference(interp):
    """Two float32 steps against the float64 reference: as close as float32 step_fn is (force, a small
    difference of large stresses, loses most digits in both)."""
    err, eager = interp["float32"]["err"], interp["float32"]["eager_err"]
    for k in err:
        assert err[k] <= 4 * eager[k] + 1e-7, (k, err[k], eager[k])
    assert max(err.values()) < 1e-4, err


def test_refuses_a_state_that_does_not_fit(interp):
    assert "State.phi" in interp["bad_state"]


def test_refuses_what_it_cannot_run(monkeypatch):
    monkeypatch.delenv("TRITON_INTERPRET", raising=False)
    from torchfrac.kernels import triton_kernel as tk

    m, _, _ = strip(H=2.52, W=4.2, G=[3.0], relax_u=False)
    with pytest.raises(ValueError, match="power of 2"):
        tk.FusedTritonStep(m, 0.005, BW=24)
    with pytest.raises(ValueError, match="RING"):
        tk.FusedTritonStep(m, 0.005, CH=8, RING=10)
    assert "node areas" in tk.unsupported(m.__class__(**{**m.__dict__, "area": m.area * 1.5}))
    assert "free mask" in tk.unsupported(m.__class__(**{**m.__dict__, "free": m.free * 0.5}))
    assert "CUDA" in tk.unsupported(m)
    with pytest.raises(ValueError, match="CUDA"):
        tk.FusedTritonStep(m, 0.005)


def _barriers(module_path: Path, name: str) -> int:
    """bar.sync count of the sm_90 build of the kernel in ``module_path``."""
    spec = importlib.util.spec_from_file_location(name, module_path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    try:
        spec.loader.exec_module(mod)
        return mod.compile_for(90, torch.float32).asm["ptx"].count("bar.sync")
    finally:
        del sys.modules[name]


def test_lowers_for_h100_with_a_barrier_per_stage(tmp_path):
    """Built for sm_90 (no GPU needed): the kernel lowers, and its 8 barriers between the 9 stages survive
    compilation (the count drops by 8 when they are removed from the source; the rest are the block sums')."""
    import torchfrac.kernels.triton_kernel as tk

    src = Path(tk.__file__).read_text()
    assert src.count("tl.debug_barrier()") == 8
    bare = tmp_path / "triton_kernel_no_barriers.py"
    bare.write_text(src.replace("tl.debug_barrier()", "pass"))
    with_barriers = _barriers(Path(tk.__file__), "torchfrac_tk_with_barriers")
    assert with_barriers - _barriers(bare, "torchfrac_tk_no_barriers") == 8


@pytest.mark.parametrize("ny, columns", [(2048, 37), (2048, 16 * 37), (1430, 77), (1430, 16 * 77), (4096, 74)])
def test_band_rows_fill_the_programs_with_little_halo(ny, columns):
    """The default bands of an H100's 528 programs: within 15 % of the ideal time (no halo, no idle program;
    the Fig. 2 grid at B = 1, 77 strips, is the worst at 13 %). Bands for 4 x 528 items cost 8-53 % here."""
    from torchfrac.kernels.triton_kernel import choose_band_rows

    rows = choose_band_rows(ny, columns, 528)
    n_bands = -(-ny // rows)
    waves = -(-(columns * n_bands) // 528)
    assert rows >= 8
    assert waves * (rows + 8) <= 1.15 * ny * columns / 528
