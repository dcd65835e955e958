"""Explore's speed ladder, its parent draw and its frontier emitters' turns: the search logic
alone (the trials these steer run in test_from_hop.py and the curriculum runs)."""

from __future__ import annotations

from collections import Counter

import numpy as np
import pytest

from acrocur.phases import ladder as ladder_mod
from acrocur.phases.explore import Elite, Explore, FrontierEmitter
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


def _explore(skill, descriptors) -> Explore:
    """An explore phase whose archive holds an elite at each of ``descriptors`` (speed, length,
    height), in the cells the phase puts them in."""
    if skill.init_params:
        skill.init_space = lambda: {"speed": BOUNDS}  # a bound hop model's range, without one
    phase = Explore(skill, seed=(0,), budget=10_000)
    x = np.full(skill.space.dim + len(skill.init_params), 0.5)
    for k, d in enumerate(descriptors):
        phase.archive[phase.cell(d)] = Elite(x, 0.0, k, d)
    return phase


def test_mutation_parents_are_drawn_by_hop_speed_first_the_fastest_most(c1):
    """An archive of 40 slow cells, 2 at a middle speed and one fast: their speeds are drawn
    in the ratio 1 : 2 : 3, whatever the number of cells at each."""
    slow = [(0.05, 0.1 * i + 0.05, 1.0 + 0.05 * j + 0.025) for i in range(20) for j in range(2)]
    middle = [(0.75, 2.05, 1.425), (0.75, 2.15, 1.425)]
    phase = _explore(make_skill("hop-flip", c1), [*slow, *middle, (1.55, 2.05, 1.425)])
    rng = np.random.default_rng(1)
    drawn = Counter(phase._draw(sorted(phase.archive), rng)[0] for _ in range(3000))
    assert sorted(drawn) == [0, 7, 15]
    assert abs(drawn[0] - 500) < 80 and abs(drawn[7] - 1000) < 100 and abs(drawn[15] - 1500) < 100


def test_beside_a_ladder_the_frontier_emitters_take_one_batch_each_in_turn(c1):
    """A hop-flip's four open frontier emitters (length and height, both ways) take turns, one
    a batch; a flip, with no ladder, runs both of its own in every batch."""
    hop_flip = _explore(make_skill("hop-flip", c1), [(0.3, 2.0, 1.4), (0.5, 1.8, 1.5)])
    turns = []
    for batch in range(4):
        hop_flip.ask(batch)
        (emitter,) = [e for e, _ in hop_flip._plan if isinstance(e, FrontierEmitter)]
        turns.append((emitter.d, emitter.direction))
    assert sorted(turns) == [(1, -1), (1, 1), (2, -1), (2, 1)]
    flip = _explore(make_skill("flip", c1), [(2.0,), (2.5,)])
    flip.ask(0)
    assert len([e for e, _ in flip._plan if isinstance(e, FrontierEmitter)]) == 2
