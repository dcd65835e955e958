"""numpy and OpenBLAS run one set of kernels in every acrocur process, so a seed gives one run
on any AVX2 CPU; a run records the kernels it ran on with its versions."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from acrocur import cpu_kernels

# What a fresh process reports: the variables acrocur leaves set, and the kernels it runs.
PROBE = (
    "import json, os, acrocur.run_folder as r; v = r.versions(); "
    "print(json.dumps([{k: os.environ.get(k) for k in ('OPENBLAS_CORETYPE',)}, "
    "{k: v[k] for k in ('openblas', 'numpy_simd')}]))"
)

needs_avx2 = pytest.mark.skipif(
    not cpu_kernels.cpu_flags() >= cpu_kernels.NEEDS,
    reason="the pinned kernels need AVX2 and FMA",
)


def _probe(**env: str) -> tuple[dict, dict]:
    clean = {k: v for k, v in os.environ.items() if k not in cpu_kernels.VARIABLES}
    out = subprocess.run(
        [sys.executable, "-W", "error::ImportWarning", "-c", PROBE],
        env={**clean, **env},
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    variables, kernels = json.loads(out)
    return variables, kernels


@needs_avx2
def test_a_fresh_process_runs_haswells_blas_and_numpys_avx2_loops_and_says_so():
    # -W error::ImportWarning: numpy warns of a feature it cannot disable; none here
    variables, kernels = _probe()
    assert variables == {"OPENBLAS_CORETYPE": cpu_kernels.PINNED_BLAS}
    assert kernels == {"openblas": cpu_kernels.PINNED_BLAS, "numpy_simd": cpu_kernels.PINNED_NUMPY}


@needs_avx2
def test_kernels_the_user_chose_are_kept_and_recorded():
    variables, kernels = _probe(OPENBLAS_CORETYPE="Sandybridge")
    assert variables == {"OPENBLAS_CORETYPE": "Sandybridge"}
    assert kernels["openblas"] == "Sandybridge"
