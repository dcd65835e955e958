"""Pictures and videos of a recorded motion: a strobe picture (as the paper's Fig. 4) drawn
with matplotlib, and a video rendered by MuJoCo's own offscreen renderer.

Both read the figure's pose from ``qpos`` alone, through a model of the same body: the strobe
draws the leg, the body and the foot as capsules seen from the side; the video renders the
scene of a copy of the model with markers on the ground every metre, from a camera that
follows the figure. Rendering needs an OpenGL context: on a machine with no display MuJoCo
uses EGL (Mesa's llvmpipe on the CPU) or OSMesa, as ``MUJOCO_GL`` says (acrocur sets ``egl``
unless it is set).
"""

from __future__ import annotations

import textwrap
from pathlib import Path

import mujoco
import numpy as np

from acrocur import mjcf as names
from acrocur.mjcf import build_spec
from acrocur.morphology import Morphology
from acrocur.replay import Motion
from acrocur.terrain import Terrain

STROBE_POSES = 50  # at most about this many poses along the motion
STROBE_SPACING = 0.08  # m of travel per pose at least, so a slow motion is not a solid block
STROBE_MIN_INTERVAL = 0.04  # s between poses at least
STROBE_HEIGHT = 3.4  # in
STROBE_DPI = 110
VIDEO_FPS = 30
VIDEO_SIZE = (640, 480)  # px, width × height
MARK_EVERY = 1.0  # m between the video's ground markers

_COLOURS = {names.LEG: "#4072bf", names.BODY: "#d97333", names.FOOT: "#333333"}


def _segments(m: mujoco.MjModel, d: mujoco.MjData, qpos: np.ndarray) -> list[tuple]:
    """(name, (x0, z0), (x1, z1), radius) of each of the figure's capsules at ``qpos``."""
    d.qpos[:] = qpos
    mujoco.mj_kinematics(m, d)
    out = []
    for name in (names.LEG, names.BODY, names.FOOT):
        g = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, name)
        centre = d.geom_xpos[g]
        axis = d.geom_xmat[g].reshape(3, 3)[:, 2]
        radius, half = m.geom_size[g, 0], m.geom_size[g, 1]
        a, b = centre - half * axis, centre + half * axis
        out.append((name, (a[0], a[2]), (b[0], b[2]), radius))
    return out


def _com(m: mujoco.MjModel, d: mujoco.MjData, qpos: np.ndarray) -> tuple[float, float]:
    d.qpos[:] = qpos
    mujoco.mj_kinematics(m, d)
    mujoco.mj_comPos(m, d)
    leg = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, names.LEG)
    return float(d.subtree_com[leg, 0]), float(d.subtree_com[leg, 2])


def pose_indices(motion: Motion, n: int = STROBE_POSES) -> list[int]:
    """Samples at regular intervals along the motion, its first and last included."""
    interval = max(STROBE_MIN_INTERVAL, motion.duration / max(1, n - 1))
    wanted = np.arange(motion.times[0], motion.times[-1], interval)
    idx = np.searchsorted(motion.times, wanted).tolist()
    last = len(motion.times) - 1
    return sorted(set(min(i, last) for i in idx) | {last})


def strobe(
    path: Path,
    morph: Morphology,
    motion: Motion,
    *,
    title: str,
    terrain: Terrain | None = None,
    windows: list[tuple[float, float]] | None = None,
    captions: list[str] | None = None,
) -> Path:
    """Draw the figure at regular intervals along the motion, with the ground (and a terrain's
    gaps and obstacles), distance marks every half metre and the centre of mass's path; save
    as PNG. With ``windows`` ((t0, t1) s), one panel per window, one above the other (a
    traversal's jumps), each headed by its caption. Distances count from the foot's start, or
    on a terrain from its start line."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    m = build_spec(morph).compile()
    d = mujoco.MjData(m)
    spans = windows or [(float(motion.times[0]), float(motion.times[-1]))]
    panels = [_panel(m, d, _window(motion, *w)) for w in spans]
    origin = 0.0 if terrain is not None else panels[0]["foot0"]
    width = max(
        float(np.clip(STROBE_HEIGHT * (p["hi"] - p["lo"]) / (p["top"] + 0.35), 7.0, 24.0))
        for p in panels
    )
    fig, axes = plt.subplots(
        len(panels), 1, figsize=(width, STROBE_HEIGHT * len(panels)), dpi=STROBE_DPI, squeeze=False
    )
    try:
        for k, (ax, p) in enumerate(zip(axes[:, 0], panels, strict=True)):
            _draw_panel(fig, ax, p, origin, terrain)
            head = title if k == 0 else ""
            if captions:
                head = (head + "\n" if head else "") + captions[k]
            # a long title (a hop-roll's three parameters, asked and achieved) wraps
            chars = max(40, int(fig.get_size_inches()[0] * 11))
            lines = [w for part in head.split("\n") for w in textwrap.wrap(part, chars)]
            ax.set_title("\n".join(lines), fontsize=10)
        fig.tight_layout()
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(path)
    finally:
        plt.close(fig)
    return path


def _window(motion: Motion, t0: float, t1: float) -> Motion:
    keep = (motion.times >= t0) & (motion.times <= t1)
    return Motion(motion.times[keep], motion.qpos[keep])


def _panel(m: mujoco.MjModel, d: mujoco.MjData, motion: Motion) -> dict:
    """What one strobe panel draws: the poses, the COM path, the extent (m)."""
    com = np.array([_com(m, d, q) for q in motion.qpos[:: max(1, len(motion.qpos) // 600)]])
    travel = float(np.ptp(com[:, 0]))
    poses = pose_indices(motion, int(np.clip(travel / STROBE_SPACING, 8, STROBE_POSES)))
    drawn = [_segments(m, d, motion.qpos[i]) for i in poses]
    ends = [p for segs in drawn for s in segs for p in (s[1], s[2])]  # every capsule's ends
    xs, zs = [p[0] for p in ends], [p[1] for p in ends]
    top = max(max(zs), float(com[:, 1].max())) + 0.25
    return {
        "com": com,
        "drawn": drawn,
        "foot0": drawn[0][2][1][0],  # where the foot started
        "lo": min(xs) - 0.3,
        "hi": max(xs) + 0.3,
        "top": top,
    }


def _draw_panel(fig, ax, p: dict, origin: float, terrain: Terrain | None) -> None:
    lo, hi, top, com, drawn = p["lo"], p["hi"], p["top"], p["com"], p["drawn"]
    ax.set_xlim(lo, hi)
    ax.set_ylim(-0.35, top)
    ax.set_aspect("equal")
    fig.canvas.draw()  # the data-to-points scale, for line widths as thick as the capsules
    bbox = ax.get_window_extent()
    points_per_m = bbox.width / (hi - lo) * 72 / fig.dpi
    ax.axhspan(-0.35, 0.0, color="#e6e3d8", zorder=0)
    ax.axhline(0.0, color="#6b6b60", lw=1.2, zorder=1)
    if terrain is not None:
        _draw_terrain(ax, terrain)
    for mark in np.arange(np.ceil((lo - origin) * 2) / 2, hi - origin, 0.5):
        x = origin + mark
        major = abs(mark - round(mark)) < 1e-9
        ax.plot([x, x], [0, -0.08 if major else -0.04], color="#6b6b60", lw=1, zorder=1)
        if major:
            ax.text(
                x,
                -0.2,
                f"{mark:.0f} m",
                ha="center",
                va="center",
                fontsize=8,
                zorder=2,
                bbox={"fc": "#e6e3d8", "ec": "none", "pad": 0.5},
            )
    ax.plot(com[:, 0], com[:, 1], ls=":", color="#7a7a7a", lw=1, zorder=2, label="COM path")
    for j, segs in enumerate(drawn):
        end = j in (0, len(drawn) - 1)
        for name, a, b, radius in segs:
            ax.plot(
                [a[0], b[0]],
                [a[1], b[1]],
                color=_COLOURS[name],
                alpha=1.0 if end else 0.3,
                lw=max(0.8, (2.0 if end else 1.2) * radius * points_per_m),
                solid_capstyle="round",
                zorder=4 if end else 3,
            )
    ax.set_yticks([0, 0.5, 1.0, 1.5, 2.0][: int(top / 0.5) + 1])
    ax.set_ylabel("height (m)", fontsize=8)
    ax.tick_params(labelsize=8)
    ax.set_xticks([])
    for side in ("top", "right", "bottom"):
        ax.spines[side].set_visible(False)
    ax.legend(loc="upper right", fontsize=7, frameon=False)


def _draw_terrain(ax, terrain: Terrain) -> None:
    """Gaps as holes in the ground, obstacles as blocks on it, the finish as a flag line."""
    from matplotlib.patches import Rectangle

    for g in terrain.gaps:
        ax.add_patch(Rectangle((g.start, -0.35), g.width, 0.36, color="#26262b", zorder=0.5))
    for o in terrain.obstacles:
        ax.add_patch(Rectangle((o.start, 0.0), o.width, o.height, color="#8c6b52", zorder=2.5))
    ax.axvline(terrain.length, color="#3a7d44", lw=1.5, ls="--", zorder=1)


def render_model(
    morph: Morphology, extent: tuple[float, float], terrain: Terrain | None = None
) -> mujoco.MjModel:
    """The body's model with what a video shows besides: a checkered ground, posts every
    ``MARK_EVERY`` metres over ``extent`` (m of x) behind the figure, a camera following it.
    Decorations only (no collisions), so any qpos of the body's model poses it the same; a
    ``terrain``'s blocks are drawn too."""
    spec = build_spec(morph, terrain=terrain)
    spec.add_texture(
        name="sky",
        type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT,
        rgb1=[0.93, 0.95, 0.98],
        rgb2=[0.62, 0.72, 0.84],
        width=256,
        height=256,
    )
    spec.add_texture(
        name="grid",
        type=mujoco.mjtTexture.mjTEXTURE_2D,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
        rgb1=[0.86, 0.86, 0.82],
        rgb2=[0.76, 0.76, 0.72],
        width=256,
        height=256,
    )
    grid = spec.add_material(name="grid", texrepeat=[2, 2], texuniform=True)
    grid.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "grid"
    ground = spec.geom(names.GROUND)
    ground.material = "grid"
    ground.rgba = [1, 1, 1, 1]
    for i, x in enumerate(np.arange(np.floor(extent[0]), extent[1] + MARK_EVERY, MARK_EVERY)):
        spec.worldbody.add_geom(
            name=f"mark_{i}",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            pos=[x, 0.5, 0.1],
            size=[0.012, 0.012, 0.1],
            rgba=[0.3, 0.3, 0.3, 1],
            contype=0,
            conaffinity=0,
        )
    spec.worldbody.add_camera(
        name="video",
        pos=[0, -3.6, 1.1],
        xyaxes=[1, 0, 0, 0, 0.12, 1],
        mode=mujoco.mjtCamLight.mjCAMLIGHT_TRACKCOM,
    )
    return spec.compile()


def video(
    path: Path,
    morph: Morphology,
    motion: Motion,
    *,
    fps: int = VIDEO_FPS,
    terrain: Terrain | None = None,
) -> Path:
    """Render the motion at real time, ``fps`` frames a second, and encode it as MP4 (H.264
    through imageio's ffmpeg)."""
    import imageio.v2 as imageio

    body = build_spec(morph).compile()
    scratch = mujoco.MjData(body)
    xs = [_com(body, scratch, q)[0] for q in (motion.qpos[0], motion.qpos[-1])]
    m = render_model(morph, (min(xs) - 2.0, max(xs) + 2.0), terrain)
    d = mujoco.MjData(m)
    width, height = VIDEO_SIZE
    frames = np.arange(motion.times[0], motion.times[-1] + 1e-9, 1.0 / fps)
    samples = np.minimum(np.searchsorted(motion.times, frames), len(motion.times) - 1)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    renderer = mujoco.Renderer(m, height=height, width=width)
    try:
        # shadows and reflections cost a CPU most of the frame time and add little from the side
        renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
        renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = False
        with imageio.get_writer(
            path, fps=fps, codec="libx264", quality=7, macro_block_size=16
        ) as writer:
            for i in samples:
                d.qpos[:] = motion.qpos[i]
                mujoco.mj_forward(m, d)
                renderer.update_scene(d, camera="video")
                writer.append_data(renderer.render())
    finally:
        renderer.close()
    return path
