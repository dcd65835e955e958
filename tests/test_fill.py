"""Explore's fill emitters: which hole they aim at, from where, and when they move on (the
search logic alone; the trials they steer run in the curriculum runs)."""

from __future__ import annotations

import numpy as np
import pytest

from acrocur.phases import fill
from acrocur.phases.explore import Elite, Explore
from acrocur.phases.fill import FillEmitter
from acrocur.skills import make_skill

BOUNDS = (0.2, 1.9)  # m/s, a hop model's verified range


def test_holes_inside_the_filled_span_come_before_its_edge():
    filled = {(0, 0), (0, 2), (1, 1), (-1, 1)}  # (0, 1) has four filled neighbours
    got = fill.holes(filled, set(), lambda c: True)
    assert got[0] == (0, 1)
    assert set(got) >= {(1, 0), (-1, 2)} and not set(got) & filled
    assert (0, 1) not in fill.holes(filled, {(0, 1)}, lambda c: True)  # skipped
    assert fill.holes(filled, set(), lambda c: c[0] == 5) == []  # none inside


def test_cells_are_two_tolerances_wide_and_a_success_in_one_is_near_its_centre():
    tol = np.array([0.14, 0.11, 0.02])
    values = (1.23, 2.05, 1.61)
    cell = fill.cell_of(values, tol)
    assert np.all(np.abs(fill.centre(cell, tol) - values) <= tol + 1e-12)


def _phase(c1):
    skill = make_skill("hop-flip", c1)
    skill.init_space = lambda: {"speed": BOUNDS}  # the bound hop model's range, without one
    return skill, Explore(skill, seed=(0,), budget=1000)


def test_a_filler_aims_at_the_hole_from_the_nearest_success_at_the_holes_hop_speed(c1):
    skill, phase = _phase(c1)
    tol = phase.fill_tol
    n = skill.space.dim
    elites = {(0.5, 1.5, 1.55): 0.1, (0.5, 1.5 + 2 * 0.11 * 2, 1.55): 0.9}
    for k, (d, u) in enumerate(elites.items()):
        phase.archive[phase.cell(d)] = Elite(np.full(n + 1, u), 0.0, k, d)
        phase.filled.add(fill.cell_of(d, tol))
    filler = phase.fillers[0]
    assert phase._aim(filler, np.random.default_rng(0))
    target = filler.target
    assert target not in phase.filled
    c = fill.centre(target, tol)
    assert BOUNDS[0] <= c[0] <= BOUNDS[1]
    start = filler.es.mean
    near = min(elites, key=lambda d: np.max(np.abs(np.array(d) - c) / tol))
    assert start[:n] == pytest.approx(np.full(n, elites[near]))
    assert start[n] == pytest.approx((c[0] - BOUNDS[0]) / (BOUNDS[1] - BOUNDS[0]))
    assert (
        phase._aim(phase.fillers[1], np.random.default_rng(0)) and phase.fillers[1].target != target
    )  # one each


def test_a_filler_moves_on_when_its_cell_is_found_and_gives_up_after_its_patience():
    e = FillEmitter((0,))
    e.aim((1, 2, 3), np.full(4, 0.5))
    e.ask()
    assert not e.tell([None, 3.0] + [None] * (fill.POPSIZE - 2), [2] * fill.POPSIZE)
    assert not e.idle
    e.ask()
    assert e.tell([0.9] + [None] * (fill.POPSIZE - 1), [9] * fill.POPSIZE)  # within its cell
    assert e.idle and e.target is None
    e.aim((4, 5, 6), np.full(4, 0.5))
    for _ in range(fill.PATIENCE):
        e.ask()
        e.tell([None] * fill.POPSIZE, [1] * fill.POPSIZE)
    assert e.idle and e.target == (4, 5, 6)  # the explore marks it unfound
