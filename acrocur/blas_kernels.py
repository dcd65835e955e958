"""The BLAS kernels that shape a trial's numbers, pinned so that a seed gives one run on any
x86-64 CPU with AVX2.

numpy and scipy each load an OpenBLAS built for every CPU (``DYNAMIC_ARCH``) that picks its
kernels for the CPU it loads on. Kernels for wider vectors add in another order, so CMA-ES's
steps and the gaits' LQR differ in their last bits, and a trial is chaotic in those bits. On
an AVX-512 machine seed 1's flip (``--skills hop,flip --trials 4000``) verified 0.61–2.53 m
with the kernels OpenBLAS chose (SkylakeX), and 1.24–2.95 m with Haswell's, as on the AVX2
machines that made the runs in README.md (docs/decisions.md, "Reproducible across machines").

This module imports nothing that loads OpenBLAS: ``acrocur/__init__.py`` calls
:func:`pin` before numpy is first imported, and OpenBLAS reads ``OPENBLAS_CORETYPE`` once,
when it loads. Workers are forked from, or import acrocur as, the main process.
"""

from __future__ import annotations

import ctypes
import os

PINNED = "Haswell"  # AVX2 and FMA: Intel since Haswell (2013), AMD since Zen (2017)
NEEDS = frozenset({"avx2", "fma"})  # what the pinned kernels execute (/proc/cpuinfo flags)
_CORENAME = (
    "scipy_openblas_get_corename64_",
    "scipy_openblas_get_corename",
    "openblas_get_corename",
)


def pin() -> None:
    """Pins OpenBLAS to :data:`PINNED` where this CPU can run it; a value the user set stays,
    and a CPU without AVX2 (or not x86) keeps OpenBLAS's own choice, named by :func:`loaded`."""
    if "OPENBLAS_CORETYPE" not in os.environ and cpu_flags() >= NEEDS:
        os.environ["OPENBLAS_CORETYPE"] = PINNED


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


def loaded() -> str:
    """The kernels of the OpenBLAS libraries this process has loaded ("Haswell"; "Haswell,
    SkylakeX" where numpy's and scipy's differ), or "unknown" where that cannot be read (not
    Linux, or a BLAS other than OpenBLAS)."""
    import numpy  # noqa: F401  (loads numpy's OpenBLAS)
    import scipy.linalg  # noqa: F401  (and scipy's, which the gaits' LQR uses)

    names = []
    for path in _mapped("openblas"):
        lib = ctypes.CDLL(path)  # already loaded: the same handle, nothing initialised again
        for symbol in _CORENAME:
            get = getattr(lib, symbol, None)
            if get is not None:
                get.restype = ctypes.c_char_p
                names.append(get().decode())
                break
    return ", ".join(sorted(set(names))) or "unknown"


def _mapped(fragment: str) -> list[str]:
    """Paths of the shared libraries mapped into this process whose file name holds
    ``fragment``."""
    try:
        with open("/proc/self/maps", encoding="utf-8", errors="replace") as f:
            paths = {line.split()[-1] for line in f if fragment in line.lower()}
    except OSError:
        return []
    return sorted(p for p in paths if p.startswith("/") and fragment in os.path.basename(p).lower())
