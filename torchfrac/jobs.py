"""Resources of one job of a sweep: its torch CPU threads and its CUDA device (no Hydra).

Jobs of a sweep that run side by side must not each take every core: a
joblib launcher runs ``n_jobs`` jobs at once, so each gets its share of the
CPUs this process may use; a submitit (SLURM) job gets the
``cpus_per_task`` it asked for. ``solver.threads`` overrides both. On a
machine with several GPUs, the jobs of a local sweep take them in turn
(job ``num`` on GPU ``num`` mod count); SLURM gives each job its own GPU
through ``CUDA_VISIBLE_DEVICES``.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from typing import Any

import torch


def available_cpus() -> int:
    """Logical CPUs this process may run on (its affinity mask, which SLURM and taskset narrow)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def launcher_kind(launcher: Mapping[str, Any] | None) -> str:
    """``joblib``, ``submitit`` or ``basic`` (jobs one after another) from a launcher config's ``_target_``."""
    target = str((launcher or {}).get("_target_", "")).lower()
    if "joblib" in target:
        return "joblib"
    if "submitit" in target:
        return "submitit"
    return "basic"


def concurrent_jobs(n_jobs: int, cpus: int) -> int:
    """Jobs a joblib ``n_jobs`` runs at once on ``cpus`` CPUs (negative: cpus + 1 + n_jobs, as joblib counts)."""
    return max(1, n_jobs if n_jobs > 0 else cpus + 1 + n_jobs)


def job_threads(threads: int | None, launcher: Mapping[str, Any] | None, cpus: int) -> int | None:
    """Torch CPU threads of one job: ``threads`` when set; a joblib job its share ``cpus // n_jobs`` (at
    least 1); a submitit job its ``cpus_per_task`` (else all of ``cpus``); None (torch's default) for a
    job that runs alone."""
    if threads is not None:
        return threads
    kind = launcher_kind(launcher)
    if kind == "joblib":
        return max(1, cpus // concurrent_jobs(int(launcher.get("n_jobs", -1)), cpus))
    if kind == "submitit":
        return int(launcher.get("cpus_per_task") or cpus)
    return None


def job_device_index(job_num: int, n_devices: int) -> int | None:
    """The CUDA device of local sweep job ``job_num`` when ``n_devices`` are visible (None: fewer than 2)."""
    return job_num % n_devices if n_devices > 1 else None


def configure_job(threads: int | None, launcher: Mapping[str, Any] | None, job_num: int, device: str) -> str:
    """Set this process's torch threads (and, for a local sweep on several GPUs, its current CUDA device)
    for one job; return a line that says what was set."""
    n = job_threads(threads, launcher, available_cpus())
    if n is not None:
        torch.set_num_threads(n)
    said = f"torch threads {torch.get_num_threads()}"
    if device != "cpu" and launcher_kind(launcher) != "submitit" and torch.cuda.is_available():
        index = job_device_index(job_num, torch.cuda.device_count())
        if index is not None:
            torch.cuda.set_device(index)
            said += f", CUDA device {index}"
    return said
