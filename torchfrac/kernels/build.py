"""Building and loading the C++ library ``csrc/fused_step.cpp`` (the fused step and the relaxation's kernels).

The shared library is compiled with ``$CXX``, else ``g++``, else the
compiler torch.compile uses, with :data:`FLAGS` (``-O3 -march=native
-fopenmp``, ...) into :func:`cache_dir` (``$TORCHFRAC_CACHE_DIR``, default
``~/.cache/torchfrac``), keyed by the source, the flags, the compiler and the
CPU, so a machine with another CPU builds its own copy. Building takes
10-20 s once; later processes load the cached file. :func:`library` checks
the library's ABI version (torchfrac.kernels.abi) and declares its entry
points; the callers (torchfrac.kernels.cpu_kernel) check every shape, dtype
and layout before they pass raw pointers. The one solver-side module that
runs a compiler and writes files.
"""

from __future__ import annotations

import ctypes
import functools
import hashlib
import logging
import os
import platform
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

from torchfrac.kernels.abi import ABI, ENTRY_POINTS

log = logging.getLogger("torchfrac")

SOURCE = Path(__file__).with_name("csrc") / "fused_step.cpp"
FLAGS = ("-O3", "-march=native", "-fno-trapping-math", "-fopenmp", "-std=c++17", "-shared", "-fPIC")


def cache_dir() -> Path:
    """Where built kernels live: ``$TORCHFRAC_CACHE_DIR``, else ``$XDG_CACHE_HOME/torchfrac``, else ``~/.cache/torchfrac``."""
    env = os.environ.get("TORCHFRAC_CACHE_DIR")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "torchfrac"


def compiler() -> str | None:
    """The C++ compiler to build with (``$CXX``, else ``g++``, else the one torch.compile uses), or None.

    torch.compile's choice is asked last: importing ``torch._inductor`` costs seconds per process, and on
    Linux it is ``$CXX`` or ``g++`` anyway."""
    for name in (os.environ.get("CXX"), "g++"):
        if name and shutil.which(name):
            return shutil.which(name)
    try:
        from torch._inductor import cpp_builder

        name = cpp_builder.get_cpp_compiler()
    except Exception as e:  # noqa: BLE001 - Inductor internals moved: no compiler
        log.debug("no compiler from torch._inductor.cpp_builder (%s)", e)
        return None
    return shutil.which(name) if name else None


def _cpu_id() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            lines = [ln for ln in f if ln.startswith(("model name", "flags"))]
        return "".join(sorted(set(lines)))
    except OSError:
        return platform.processor() + platform.machine()


def _build(cxx: str) -> Path:
    version = subprocess.run([cxx, "--version"], check=False, capture_output=True, text=True).stdout
    key = hashlib.sha256("\0".join([SOURCE.read_text(), " ".join(FLAGS), version, _cpu_id()]).encode()).hexdigest()
    out = cache_dir() / f"fused_step_{key[:16]}.so"
    if out.exists():
        return out
    out.parent.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    log.info("building the fused CPU step kernel (once per machine, 10-20 s): %s", out)
    fd, tmp = tempfile.mkstemp(suffix=".so", dir=out.parent)
    os.close(fd)
    try:
        res = subprocess.run([cxx, *FLAGS, "-o", tmp, str(SOURCE)], check=False, capture_output=True, text=True)
        if res.returncode != 0:
            raise RuntimeError(f"building {SOURCE.name} with {cxx} failed:\n{res.stderr[-2000:]}")
        os.replace(tmp, out)  # atomic: concurrent builders (sweep jobs) each publish a complete file
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    log.info("fused CPU step kernel built in %.1f s", time.perf_counter() - t0)
    return out


@functools.cache
def library() -> ctypes.CDLL:
    """The loaded kernel library (built on first use); RuntimeError if it cannot be built or loaded."""
    cxx = compiler()
    if cxx is None:
        raise RuntimeError("no C++ compiler found ($CXX, g++) to build the fused CPU step")
    lib = ctypes.CDLL(str(_build(cxx)))
    if lib.torchfrac_fused_abi() != ABI:
        raise RuntimeError("the cached fused CPU step has another ABI; remove it from " + str(cache_dir()))
    for name in ENTRY_POINTS:
        fn = getattr(lib, name)
        fn.restype = ctypes.c_int
        fn.argtypes = [ctypes.POINTER(ctypes.c_int64), ctypes.POINTER(ctypes.c_double),
                       ctypes.POINTER(ctypes.c_void_p)]
    return lib


@functools.cache
def available() -> bool:
    """Whether the fused CPU step can be built and loaded here (logs why not, once)."""
    try:
        library()
    except Exception as e:  # noqa: BLE001 - any failure means "not available"; the caller falls back
        log.warning("fused CPU step unavailable: %s", str(e).splitlines()[0] if str(e) else type(e).__name__)
        return False
    return True
