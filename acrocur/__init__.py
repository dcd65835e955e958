"""acrocur: curriculum learning of parameterized motor skills for a planar acrobot in MuJoCo."""

import os

from acrocur import cpu_kernels

# A batch trainer runs where there is no display: MuJoCo's offscreen renderer then needs EGL
# (Mesa's llvmpipe on the CPU). Set before MuJoCo is first imported; MUJOCO_GL=osmesa overrides.
os.environ.setdefault("MUJOCO_GL", "egl")

# Before numpy first loads: one set of kernels, so a seed gives one run on any AVX2 CPU.
cpu_kernels.pin()
