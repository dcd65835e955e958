"""Explore's speed ladder and its parent draw: the search logic alone (the trials these steer
run in test_from_hop.py and the curriculum runs)."""

from __future__ import annotations

from collections import Counter

import numpy as np
import pytest

from acrocur.phases import ladder as ladder_mod
from acrocur.phases.explore import Elite, Explore
from acrocur.phases.ladder import Ladder
from acrocur.skills import make_skill

BOUNDS = (0.05, 1.95)  # m/s, a hop model's verified range


def _search_without_success(lad: Ladder, reached: float) -> None:
    """Every generation of every try on the present rung, none reaching it."""
    for _ in range(ladder_mod.TRIES * ladder_mod.PATIENCE):
        lad.ask(np.full(5, 0.5))
        lad.tell([1.0] * ladder_mod.POPSIZE, reached)


def test_a_rung_not_climbed_is_leapt_over_and_reaching_one_steps_on_from_there():
    lad = Ladder("speed", +1, (0,))
    step = ladder_mod.STEP
    assert lad.aim(0.3, BOUNDS) == pytest.approx(0.3 + step)
    _search_without_success(lad, 0.3)
    assert lad.aim(0.3, BOUNDS) == pytest.approx(0.3 + 2 * step)  # the next one over
    assert lad.aim(0.3 + 2 * step, BOUNDS) == pytest.approx(0.3 + 3 * step)  # climbed: one step


def test_the_ladder_ends_at_the_edge_reached_or_tried():
    up = Ladder("speed", +1, (0,))
    assert up.aim(1.9, BOUNDS) == pytest.approx(1.95)  # the last rung is the edge itself
    _search_without_success(up, 1.9)
    assert up.finished and up.aim(1.9, BOUNDS) is None
    down = Ladder("speed", -1, (0,))
    assert down.aim(0.05, BOUNDS) is None  # the slowest hop is reached already


def test_mutation_parents_are_drawn_by_hop_speed_first(c1):
    """An archive of 40 slow cells and one fast one: the fast cell is drawn as often as all the
    slow ones together."""
    skill = make_skill("hop-flip", c1)
    skill.init_space = lambda: {"speed": BOUNDS}  # the bound hop model's range, without one
    phase = Explore(skill, seed=(0,), budget=10)
    x = np.zeros(skill.space.dim + 1)
    slow = [(0, i, 10 + j) for i in range(20) for j in range(2)]
    fast = [(15, 12, 12)]
    for k, cell in enumerate(slow + fast):
        phase.archive[cell] = Elite(x, 0.0, k, tuple(float(c) for c in cell))
    rng = np.random.default_rng(1)
    drawn = Counter(phase._draw(sorted(phase.archive), rng)[0] for _ in range(2000))
    assert abs(drawn[15] - drawn[0]) < 200  # about 1000 each
