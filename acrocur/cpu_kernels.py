"""The CPU kernels that shape a trial's numbers, pinned so that a seed gives one run on any
x86-64 CPU with AVX2.

OpenBLAS (numpy's and scipy's) and numpy's own SIMD loops choose kernels for the CPU they load
on. Wider vectors add in another order, and numpy's AVX-512 loops compute ``log1p`` or
``arctan2`` otherwise, so CMA-ES's steps and the gaits' LQR differ in their last bits, and a
trial is chaotic in those bits (docs/decisions.md).

This module imports nothing that loads numpy: ``acrocur/__init__.py`` calls :func:`pin` before
numpy is first imported, and both libraries read their variable once, when they load. The pool's
workers are forked from the main process; Ray's get the variables from the job's environment
(``runner.RayRunner``).
"""

from __future__ import annotations

import ctypes
import os
from importlib import metadata

NEEDS = frozenset({"avx2", "fma"})  # what the pinned kernels execute (/proc/cpuinfo flags)
PINNED_BLAS = "Haswell"  # AVX2 and FMA: Intel since Haswell (2013), AMD since Zen (2017)
PINNED_NUMPY = "X86_V3"  # numpy's AVX2 and FMA loops: what it runs on an AVX2 machine
# numpy's dispatch targets beyond AVX2, by release: a name numpy does not dispatch is not an
# error, but an ImportWarning
_NUMPY_AVX512 = {
    "2.4": "X86_V4 AVX512_ICL AVX512_SPR",
    "older": "AVX512F AVX512CD AVX512_KNL AVX512_KNM AVX512_SKX AVX512_CLX AVX512_CNL "
    "AVX512_ICL AVX512_SPR",
}
# the function naming OpenBLAS's kernels: numpy's OpenBLAS (64-bit ints), scipy's, a plain build's
_CORENAME = (
    "scipy_openblas_get_corename64_",
    "scipy_openblas_get_corename",
    "openblas_get_corename",
)
VARIABLES = ("OPENBLAS_CORETYPE", "NPY_DISABLE_CPU_FEATURES")  # what pin() sets


def pin() -> None:
    """Pins OpenBLAS to Haswell's kernels and numpy to its AVX2 loops, where this CPU has AVX2
    and FMA. A variable the user set stays, and other CPUs keep the libraries' own choice: either
    way :func:`loaded` names what runs."""
    flags = cpu_flags()
    if not flags >= NEEDS:
        return
    os.environ.setdefault("OPENBLAS_CORETYPE", PINNED_BLAS)
    if "avx512f" in flags:  # below AVX-512 numpy runs its AVX2 loops anyway
        os.environ.setdefault("NPY_DISABLE_CPU_FEATURES", _numpy_avx512())


def _numpy_avx512() -> str:
    try:
        major, minor = (int(p) for p in metadata.version("numpy").split(".")[:2])
    except (metadata.PackageNotFoundError, ValueError):
        return _NUMPY_AVX512["2.4"]
    return _NUMPY_AVX512["2.4" if (major, minor) >= (2, 4) else "older"]


def cpu_flags() -> set[str]:
    """The CPU's feature flags as Linux lists them; empty where there is no ``/proc/cpuinfo``."""
    try:
        with open("/proc/cpuinfo", encoding="ascii", errors="replace") as f:
            for line in f:
                if line.startswith("flags"):
                    return set(line.partition(":")[2].split())
    except OSError:
        pass
    return set()


def loaded() -> dict[str, str]:
    """What this process runs: OpenBLAS's kernels (``openblas``: "Haswell"; "Haswell, SkylakeX"
    where numpy's and scipy's differ) and numpy's loops above its baseline (``numpy_simd``:
    "X86_V3"); "unknown" where that cannot be read."""
    import numpy
    import scipy.linalg  # noqa: F401  (loads scipy's OpenBLAS, which the gaits' LQR uses)

    names = []
    for path in _mapped("openblas"):
        lib = ctypes.CDLL(path)  # already loaded: the same handle, nothing initialised again
        for symbol in _CORENAME:
            get = getattr(lib, symbol, None)
            if get is not None:
                get.restype = ctypes.c_char_p
                names.append(get().decode())
                break
    try:
        loops = numpy.lib.introspect.opt_func_info()
        targets = {sig["current"] for func in loops.values() for sig in func.values()}
        simd = ", ".join(sorted(t for t in targets if not t.startswith("baseline")))
    except AttributeError:  # numpy before 2.0
        simd = ""
    return {
        "openblas": ", ".join(sorted(set(names))) or "unknown",
        "numpy_simd": simd or "unknown",
    }


def _mapped(fragment: str) -> list[str]:
    """Paths of the shared libraries mapped into this process whose file name holds
    ``fragment``."""
    try:
        with open("/proc/self/maps", encoding="utf-8", errors="replace") as f:
            paths = {line.split()[-1] for line in f if fragment in line.lower()}
    except OSError:
        return []
    return sorted(p for p in paths if p.startswith("/") and fragment in os.path.basename(p).lower())
