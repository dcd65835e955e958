"""acrocur: curriculum learning of parameterized motor skills for a planar acrobot in MuJoCo."""

import os

# A batch trainer runs where there is no display: MuJoCo's offscreen renderer then needs EGL
# (Mesa's llvmpipe on the CPU). Set before MuJoCo is first imported; MUJOCO_GL=osmesa overrides.
os.environ.setdefault("MUJOCO_GL", "egl")
