"""Terrain as data, its random generator, its scene in MuJoCo, and the planner's choice of a
jump over a feature (with jumps made here; the traversals of a learned run: test_traverse.py)."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from acrocur import terrain as T
from acrocur.action import Action, Piece
from acrocur.mjcf import TERRAIN, compile_model
from acrocur.simulator import Simulator
from acrocur.traverse.jumps import BIN, Jump
from acrocur.traverse.planner import MARGIN, Planner

REACH = T.Reach(gap=1.2, obstacle=0.24, spacing=18.0)


def test_a_terrain_file_reads_back_what_it_was_written_from(tmp_path):
    terrain = T.Terrain(
        "course",
        30.0,
        (T.Gap(5.0, 1.1),),
        (T.Obstacle(15.0, 0.2, 0.15),),
        seed=3,
        difficulty="easy",
    )
    path = tmp_path / "course.toml"
    path.write_text(terrain.to_toml())
    assert T.load(path) == terrain
    assert [type(f).__name__ for f in terrain.features] == ["Gap", "Obstacle"]


@pytest.mark.parametrize(
    "text, named",
    [
        ("length = 20.0\nwidth = 3", "unknown field 'width'"),
        ("name = 'x'", "length (m, the finish line's x) is missing"),
        ("length = 20.0\n[[gap]]\nstart = 5.0", "gap 1: width (m) is missing"),
        ("length = 20.0\n[[gap]]\nstart = 5.0\nwidth = -1.0", "gap 1: width must be positive"),
        ("length = 20.0\n[[gap]]\nstart = 5.0\nwidth = 'wide'", "gap 1: width must be a finite"),
        (
            "length = 20.0\n[[gap]]\nstart = 1.0\nwidth = 0.5",
            "must lie between 2.0 m and the finish",
        ),
        (
            "length = 20.0\n[[gap]]\nstart = 5.0\nwidth = 1.0\n"
            "[[obstacle]]\nstart = 5.5\nwidth = 0.2\nheight = 0.1",
            "obstacle 1 at 5.50-5.70 m overlaps the feature before it",
        ),
        (
            "length = 20.0\n[[obstacle]]\nstart = 5.0\nwidth = 0.2\nheight = 0.1\ncolour = 1",
            "'colour'",
        ),
        ("length = [", "not valid TOML"),
    ],
)
def test_a_bad_terrain_file_is_refused_naming_the_bad_field(tmp_path, text, named):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(T.TerrainError) as e:
        T.load(path)
    assert named in str(e.value) and str(path) in str(e.value)


def test_a_missing_terrain_file_is_named(tmp_path):
    with pytest.raises(T.TerrainError, match="no such terrain file"):
        T.load(tmp_path / "nowhere.toml")


def test_random_terrains_follow_their_seed_and_stay_within_the_reach():
    assert T.generate(7, "medium", REACH) == T.generate(7, "medium", REACH)
    assert T.generate(7, "medium", REACH) != T.generate(8, "medium", REACH)
    for difficulty, spec in T.DIFFICULTY.items():
        for seed in range(30):
            t = T.generate(seed, difficulty, REACH)
            assert spec.features[0] <= len(t.features) <= spec.features[1]
            assert all(g.width <= REACH.gap * spec.gap_share[1] + 1e-9 for g in t.gaps)
            assert all(
                o.height <= REACH.obstacle * spec.obstacle_share[1] + 0.01 for o in t.obstacles
            )
            fs = t.features
            assert fs[0].start >= T.CLEAR_START and fs[-1].end < t.length
            # free ground between features: a jump's run-up and its recovery
            assert all(
                b.start - a.end >= REACH.spacing * spec.spacing - 1e-6
                for a, b in zip(fs, fs[1:], strict=False)
            )
    with pytest.raises(T.TerrainError, match="difficulty must be one of easy, medium, hard"):
        T.generate(1, "brutal", REACH)


def _dropped_onto(c1, terrain: T.Terrain, x: float) -> float:
    """m: the figure's COM height at its first landing, dropped from 0.6 m up with its foot's
    centre at x."""
    sim = Simulator(c1, timestep=0.0005, terrain=terrain)
    qpos, qvel = sim.rest_state()
    qpos = qpos.copy()
    qpos[0], qpos[1] = x, qpos[1] + 0.6
    sim.reset(qpos, qvel)
    # the hip held straight while it falls, until the first landing
    ep = sim.run(lambda landing, k: Action((Piece(0.0, 0.0, 300.0),)) if k == 0 else None)
    assert ep.landings, "the foot never touched anything"
    return ep.landings[0].state.com_z


def test_an_obstacle_is_a_block_the_foot_lands_on_and_a_gap_is_drawn_only(c1):
    course = T.Terrain("t", 20.0, (T.Gap(5.0, 1.0),), (T.Obstacle(10.0, 0.4, 0.3),))
    model = compile_model(c1, terrain=course)
    names = {model.geom(i).name for i in range(model.ngeom)}
    assert {f"{TERRAIN}gap_0", f"{TERRAIN}obstacle_0"} <= names
    flat = _dropped_onto(c1, T.Terrain("flat", 20.0), 10.2)
    assert _dropped_onto(c1, course, 10.2) == pytest.approx(flat + 0.3, abs=0.02)
    # the ground stays the plane the skills were learned on: a gap does not carve it, the
    # traversal's landing check does (below)
    assert _dropped_onto(c1, course, 5.5) == pytest.approx(flat, abs=1e-9)


def _jump(landing: float, apex: float = 0.8) -> Jump:
    """A hop-flip made by hand: it touches the ground over a foot's length at its take-off and
    its landing, and flies between, lowest ``apex`` m up at mid-flight."""
    xs = np.arange(-0.2, landing + 3.0, BIN) + BIN / 2
    low = np.full(len(xs), math.inf)
    mid = landing / 2
    flying = (xs > 0.15) & (xs < landing - 0.15)
    low[flying] = apex * (1 - ((xs[flying] - mid) / mid) ** 2) + 0.05
    for lo, hi in ((-0.15, 0.15), (landing - 0.15, landing + 3.0)):  # the feet, and hops after
        low[(xs >= lo) & (xs <= hi)] = 0.0
    return Jump("hop-flip", 1, {}, [], -0.2, list(low), landing, landing + 3.0, [[0.0] * 6], [True])


def _planner(terrain, jumps, stride=0.37):
    return Planner(None, None, 1.4, {}, terrain=terrain, jumps=jumps, stride=stride, foot=0.3)


def test_the_planner_fires_a_jump_whose_landing_clears_the_gap_with_room():
    course = T.Terrain("t", 30.0, (T.Gap(10.0, 1.2),))
    short, long = _jump(1.5), _jump(2.0)
    p = _planner(course, [short, long])
    # from 9.5 m the short one lands in the gap, the long one with its heel 0.15 m past it
    assert p.room(short, 9.5) < 0 and p.room(long, 9.5) == pytest.approx(
        0.15 - MARGIN, abs=1.5 * BIN
    )
    assert p.best(9.5, course.gaps[0]) == (p.room(long, 9.5), long)
    # a take-off whose toe is within MARGIN of the gap's edge leaves no room
    assert p.room(long, 10.0 - 0.15 - MARGIN / 2) < 0
    assert p.off_ground(10.5) == "in gap 1 at 10.00-11.20 m"
    assert p.off_ground(9.9) == "in gap 1 at 10.00-11.20 m"  # its toe over the edge
    assert p.off_ground(9.8) is None


def test_the_planner_clears_an_obstacle_only_below_the_flight():
    course = T.Terrain("t", 30.0, obstacles=(T.Obstacle(10.0, 0.2, 0.3),))
    low, high = _jump(2.0, apex=0.35), _jump(2.0, apex=0.9)
    p = _planner(course, [low, high])
    take_off = 10.1 - 1.0  # the obstacle under the flight's middle
    assert p.room(low, take_off) < 0 < p.room(high, take_off)


def test_the_planner_lines_a_jump_up_toward_the_take_offs_that_clear_a_feature():
    course = T.Terrain("t", 30.0, (T.Gap(10.0, 1.2),))
    gap = course.gaps[0]
    p = _planner(course, [_jump(2.0)])
    window = p.take_offs(gap, spares=False)
    # from its landing's heel past the gap (about 9.45 m) to its toe short of it (about 9.75 m)
    assert 9.40 < window.min() < 9.55 and 9.65 < window.max() < 9.80
    assert np.allclose(np.diff(window), BIN)  # one range, every bin
    landings = [SimpleNamespace(foot_x=x) for x in (9.0, 9.3)]  # short of it: how far short
    assert p.aim(landings, gap) == pytest.approx(window.min() - 9.3 - BIN / 2)
    assert p.aim([SimpleNamespace(foot_x=9.6)], gap) == 0.0  # in it
    assert p.aim([SimpleNamespace(foot_x=x) for x in (9.9, 10.3)], gap) == math.inf  # past it


def test_terrain_counts_its_features_as_a_sentence_says_them():
    assert T.Terrain("t", 9.0, (T.Gap(3.0, 1.0),)).counted() == "1 gap, 0 obstacles"
    two = T.Terrain("t", 9.0, obstacles=(T.Obstacle(3.0, 0.2, 0.1), T.Obstacle(6.0, 0.2, 0.1)))
    assert two.counted() == "0 gaps, 2 obstacles"
