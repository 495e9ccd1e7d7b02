"""Writes tests/data/checkpoint_v3_treadmill.pt and its reference, run with the code of commit d3cdfea (before
the run loop became callbacks): ``git worktree add /tmp/old d3cdfea && PYTHONPATH=/tmp/old python
tests/data/make_v3_checkpoint.py /tmp/fixture`` then copy the two files here.

A treadmill of two members (different shifts) with quenched noise, the preload start and its load ramp (still
ramping at the checkpoint, t = 3 tau), float32 eager steps, stopped at t = 3 of a run to t = 6; the reference is
the old code's uninterrupted run to t = 6 (its series and the per-member sums of its final state)."""

import sys
from pathlib import Path

import numpy as np

from torchfrac.config import to_config
from torchfrac.simulation import STATE_FIELDS, Simulation

CFG = {"geometry": {"kind": "treadmill", "H": 4.41, "W": 6.3, "crack_tip": 0.5, "end_margin": 1.0},
       "load": {"G0_over_Gamma0": [2.0, 2.6]}, "noise": {"amplitude": 1e-3, "seed": 1},
       "init": {"ramp_time": 5.0}, "time": {"t_end": 6.0}, "dtype": "float32", "solver": {"compile": "false"},
       "output": {"interval": 0.5, "progress": False, "plot": False, "checkpoint_interval": None,
                  "checkpoint_wall_interval": None}}
SERIES = ("tip_x", "total_energy", "window_offset", "treadmill_energy", "ramp_work", "applied_eps_yy", "d")


def main(out: Path) -> None:
    cfg = to_config(CFG)
    cfg.output.path = str(out / "first/run.nc")
    cfg.time.t_end = 3.0
    Simulation.from_config(cfg).run()
    full = Simulation.from_config(to_config(CFG))
    ds = full.run()
    np.savez(out / "checkpoint_v3_treadmill_reference.npz", time=ds.time.values,
             **{k: ds[k].values for k in SERIES},
             **{f"state_{k}": getattr(full.state, k).double().sum(dim=tuple(range(1, getattr(full.state, k).dim())))
                .numpy() for k in STATE_FIELDS})
    (out / "first/checkpoint.pt").rename(out / "checkpoint_v3_treadmill.pt")


if __name__ == "__main__":
    main(Path(sys.argv[1]))
