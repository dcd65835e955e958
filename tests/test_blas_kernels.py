"""OpenBLAS runs one kernel set in every acrocur process, so a seed gives one run on any AVX2
CPU; the kernels a run ran on are recorded with its versions."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from acrocur import blas_kernels

# What a fresh process reports: the variable acrocur leaves set, and the kernels loaded.
PROBE = (
    "import os, acrocur.run_folder as r; "
    "print(os.environ.get('OPENBLAS_CORETYPE'), '|', r.versions()['openblas'])"
)


def _probe(**env: str) -> tuple[str, str]:
    clean = {k: v for k, v in os.environ.items() if k != "OPENBLAS_CORETYPE"}
    out = subprocess.run(
        [sys.executable, "-c", PROBE],
        env={**clean, **env},
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    variable, _, cores = out.strip().partition(" | ")
    return variable, cores


needs_avx2 = pytest.mark.skipif(
    not blas_kernels.cpu_flags() >= blas_kernels.NEEDS,
    reason="the pinned kernels need AVX2 and FMA",
)


@needs_avx2
def test_a_fresh_process_runs_numpys_and_scipys_openblas_on_the_pinned_kernels():
    assert _probe() == (blas_kernels.PINNED, blas_kernels.PINNED)


@needs_avx2
def test_a_kernel_set_the_user_chose_is_kept_and_recorded():
    assert _probe(OPENBLAS_CORETYPE="Sandybridge") == ("Sandybridge", "Sandybridge")
