"""acrocur: curriculum learning of parameterized motor skills for a planar acrobot in MuJoCo."""

import os

from acrocur import blas_kernels

# A batch trainer runs where there is no display: MuJoCo's offscreen renderer then needs EGL
# (Mesa's llvmpipe on the CPU). Set before MuJoCo is first imported; MUJOCO_GL=osmesa overrides.
os.environ.setdefault("MUJOCO_GL", "egl")

# Before numpy first loads OpenBLAS: one kernel set, so a seed gives one run on any AVX2 CPU.
blas_kernels.pin()
