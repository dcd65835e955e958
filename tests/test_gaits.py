"""The gait library (fixed points of the one-hop map, LQR gains) and the recovery built on it,
on the real MuJoCo and a small learned hop model."""

from __future__ import annotations

import math

import numpy as np
import pytest

from acrocur import gait_search, gaits, recovery, skill_model
from acrocur.mjcf import DEFAULT_TIMESTEP
from acrocur.physics import FigureState
from acrocur.runner import make_runner
from acrocur.simulator import Simulator
from acrocur.skills import make_skill


@pytest.fixture(scope="module")
def library(c1, learned_run):
    hop = skill_model.load(learned_run, "hop")
    sim = Simulator(c1, timestep=DEFAULT_TIMESTEP)
    return hop, gait_search.build(sim, hop, top=hop.verified[1] + 0.3)


def test_every_gait_returns_to_its_own_landing_at_its_speed(c1, library):
    hop, lib = library
    lo, hi = hop.verified
    assert lib.speeds == sorted(lib.speeds) and len(lib.speeds) >= 3
    assert lo - 0.1 <= lib.speeds[0] and lib.learned_top <= hi + 1e-9
    assert lib.speeds[-1] > lib.learned_top, "the continuation found no faster gait"
    finder = gait_search.GaitFinder(Simulator(c1, timestep=DEFAULT_TIMESTEP), hop)
    base = finder.steady(lib.learned_top)
    for i, v in enumerate(lib.speeds):
        if v <= lib.learned_top:
            continue  # (a learned gait's fixed point is measured from its own steady landing)
        e, p = np.array(lib.e[i]), np.array(lib.p[i])
        e1, speed = finder.one_hop(base, e, p)
        assert np.abs(e1 - e).max() <= gait_search.FIXED_POINT_TOLERANCE
        assert speed == pytest.approx(v, abs=0.02)


def test_the_feedback_holds_the_fastest_gait_from_a_perturbed_landing(c1, library):
    hop, lib = library
    sim = Simulator(c1, timestep=DEFAULT_TIMESTEP)
    finder = gait_search.GaitFinder(sim, hop)
    i = len(lib.speeds) - 1
    rng = np.random.default_rng(0)
    stood = []
    for _ in range(3):
        finder.place(
            finder.steady(lib.learned_top),
            np.array(lib.e[i]) + rng.normal(size=6) * gaits.STATE_SCALE * 0.2,
        )
        start = sim.physics.state()
        ep = sim.run(lambda L, k, s=start: lib.hop(i, L.state if L else s) if k < 20 else None)
        stood.append(len(ep.landings))
    assert stood == [20, 20, 20]


def test_a_ramp_moves_one_step_at_a_time_and_the_library_round_trips(library):
    _, lib = library
    top = len(lib.speeds) - 1
    # the gait 0.1 m/s below the top (the continuation may have found one between), or the
    # next one down where the library has a gap
    down = lib.step_toward(top, 0.0, 0.1)
    assert down < top and lib.speeds[top] - lib.speeds[down] <= max(
        0.1 + 1e-9, lib.speeds[top] - lib.speeds[top - 1]
    )
    assert lib.step_toward(0, lib.speeds[0], 0.1) == 0
    assert gaits.GaitLibrary.from_dict(lib.to_dict()).to_dict() == lib.to_dict()
    p = np.array(lib.p[0])
    np.testing.assert_allclose(gaits.params(gaits.action(p)), p)


def test_a_ramp_reaches_each_gait_from_its_neighbours_landing(c1, library):
    """As a speed change steps: from a gait's landing (its pose on the figure at rest), hops
    on the next gait either way land on that gait, and so do hops on each gait itself."""
    _, lib = library
    sim = Simulator(c1, timestep=DEFAULT_TIMESTEP)

    def lands_on(i: int, j: int) -> bool:
        sim.reset(*lib.landing_pose(sim, lib.speeds[i]))
        start = sim.physics.state()
        hops = gait_search.LINK_HOPS

        def control(landing, k):
            if landing is None:
                return lib.hop(i, start)
            return lib.hop(j, landing.state) if k <= hops else None

        ep = sim.run(control)
        # the build judged it placed elsewhere on the flat ground (its own steady landing):
        # the same state but for x, and a marginal link can end on either side of the line
        off = lib.off(lib.speeds[j], ep.landings[-1].state)
        return ep.completed and off < 2 * gait_search.LINK_TOLERANCE

    n = len(lib.speeds)
    assert all(lands_on(i, i) for i in range(n))
    assert all(lands_on(i, i + 1) and lands_on(i + 1, i) for i in range(n - 1))


def test_a_ramp_holds_the_mix_halfway_between_two_gaits(c1, library):
    """A ramp moves its gait in steps smaller than the library's (a mix of the two around it):
    hops on the mix halfway between two neighbours, from either's landing, hold on it."""
    _, lib = library
    sim = Simulator(c1, timestep=DEFAULT_TIMESTEP)
    ends = []
    for a, b in zip(lib.speeds, lib.speeds[1:], strict=False):
        half = (a + b) / 2
        for start in (a, b):
            sim.reset(*lib.landing_pose(sim, start))
            first = lib.hop_at(start, sim.physics.state())

            def control(landing, k, half=half, first=first):
                if landing is None:
                    return first
                return lib.hop_at(half, landing.state) if k <= gait_search.HOLD_HOPS else None

            ep = sim.run(control)
            ends.append(lib.off(half, ep.landings[-1].state) if ep.completed else np.inf)
    # placed on the figure at rest, not on the landing the build judged it on (as above), and
    # a mix the build could not mend is left (the pairs closest together are not checked): a
    # landing a physics step earlier or later can bounce once, so most, not all, end on the mix
    near = np.mean(np.array(ends) < 2 * gait_search.HOLD_TOLERANCE)
    assert near >= 0.8, f"{near:.0%} of the mixes ended on them: {np.round(ends, 2)}"


def test_a_gait_whose_gain_fails_gets_one_that_holds_or_goes(c1, library):
    """The hold check, on a real hop model: a gait given the opposite of its gain, which does
    not hold it, is given another that holds it from its neighbours' landings over
    ``HOLD_HOPS``, or else is dropped."""
    hop, lib = library
    finder = gait_search.GaitFinder(Simulator(c1, timestep=DEFAULT_TIMESTEP), hop)
    found = {v: tuple(np.array(x) for x in lib.at(v)) for v in lib.speeds}
    bases = {v: finder.steady(v) for v in lib.speeds if v <= lib.learned_top}
    bases = {v: s for v, s in bases.items() if s is not None}
    assert len(found) >= 3 and bases
    inner = lib.speeds[1:-1]
    bad = inner[len(inner) // 2]
    base = bases[min(bases, key=lambda u: (abs(u - bad), u))]
    e, p, K = found[bad]
    i = lib.speeds.index(bad)
    neighbours = [found[lib.speeds[i - 1]], found[lib.speeds[i + 1]]]
    assert not gait_search._holds(finder, base, neighbours, (e, p, -K))
    found[bad] = (e, p, -K)
    gait_search._held(finder, found, bases)
    if bad not in found:
        return  # dropped: no gain held it
    assert not np.array_equal(found[bad][2], -K)
    kept = [v for v in lib.speeds if v in found]  # its neighbours now (of the library's own)
    k = kept.index(bad)
    now = [found[v] for v in kept[max(0, k - 1) : k + 2] if v != bad]
    assert gait_search._holds(finder, base, now, found[bad])


def test_the_continuation_steps_on_its_lattice_to_a_limit_off_it(c1, library):
    """Slower gaits by continuation from the slowest toward a limit that is no whole number of
    steps: it stops, and every gait it adds is on the steps' lattice, between, and a fixed
    point at its speed."""
    hop, lib = library
    finder = gait_search.GaitFinder(Simulator(c1, timestep=DEFAULT_TIMESTEP), hop)
    v = lib.speeds[0]
    base = finder.steady(v) if v <= lib.learned_top else None
    if base is None:
        base = finder.steady(lib.learned_top)
    found = {v: tuple(np.array(x) for x in lib.at(v))}
    limit = v - 0.0731
    gait_search._continue(finder, found, base, v, gait_search._on_steps(limit, math.ceil))
    for u, (e, p, _) in found.items():
        if u == v:
            continue
        assert limit <= u < v
        assert abs(u / gait_search.MIN_STEP - round(u / gait_search.MIN_STEP)) < 1e-6
        e1, speed = finder.one_hop(base, e, p)
        assert np.abs(e1 - e).max() <= gait_search.FIXED_POINT_TOLERANCE
        assert speed == pytest.approx(u, abs=gait_search.SPEED_TOLERANCE)


def test_a_steady_hops_landing_is_on_its_own_gait_and_off_the_others(c1, library):
    hop, lib = library
    v = lib.speeds[lib.index(min(1.0, lib.learned_top))]
    landing = gait_search.GaitFinder(Simulator(c1, timestep=DEFAULT_TIMESTEP), hop).steady(v)
    far = max(lib.speeds, key=lambda u: abs(u - v))  # a gait at least 0.3 m/s away
    assert abs(far - v) >= 0.3
    assert lib.off(v, landing) <= recovery.SETTLED < lib.off(far, landing)


def test_a_ramp_crosses_a_gap_in_the_library_both_ways():
    """Gaits 0.1 m/s apart but for a gap from 1.2 to 1.7 m/s (seed 2's library on C1): a
    ramp steps over it to the gait beyond, and stops at the gait nearest its target."""
    speeds = [0.8, 0.9, 1.0, 1.1, 1.2, 1.7, 1.8, 1.9]
    n = len(speeds)
    lib = gaits.GaitLibrary(speeds, [[0.0] * 6] * n, [[0.0] * 8] * n, [[[0.0] * 6] * 8] * n, 1.2)

    def ramp(start: float, target: float) -> list[float]:
        i, path = lib.index(start), [start]
        for _ in range(2 * n):
            i = lib.step_toward(i, target, 0.1)
            path.append(lib.speeds[i])
        return list(dict.fromkeys(path))  # the gaits passed, in order

    assert ramp(1.9, 0.9) == [1.9, 1.8, 1.7, 1.2, 1.1, 1.0, 0.9]
    assert ramp(0.8, 1.8) == [0.8, 0.9, 1.0, 1.1, 1.2, 1.7, 1.8]
    assert ramp(1.7, 1.4) == [1.7, 1.2]  # 1.4 is nearest 1.2: there it stays
    assert ramp(1.0, 1.04) == [1.0]


def test_a_chains_ramp_moves_on_from_a_hop_and_stumble_cycle_but_not_from_a_drift():
    """A landing on the fastest gait's side and a stumble far off, over and over (a period-2
    cycle seed 1's recovery locked into for 60 hops at 1.9 m/s): still from one to the one
    two before, the ramp moves on; landings that keep moving keep it where it is."""
    speeds = [round(1.0 + 0.1 * i, 1) for i in range(10)]
    e = [gaits.landing_vector(_landing(0.1, 2.0 + 0.1 * i)).tolist() for i in range(10)]
    n = len(speeds)
    lib = gaits.GaitLibrary(speeds, e, [[0.0] * 8] * n, [[[0.0] * 6] * 8] * n, 1.0)
    hop, stumble = _landing(0.1, 3.2), _landing(0.1, 0.6)  # 3 scales past 1.9's, and far off

    def held(landings) -> list[float]:
        ramp = recovery.SettlingRecovery(recovery.RecoveryModel([], lib, 1.0), [], 1.0)
        out = []
        for state in landings:
            ramp.next(state)
            out.append(round(ramp.held, 3))
        return out

    assert held([hop, stumble, hop, stumble, hop]) == [1.9, 1.9, 1.85, 1.8, 1.75]
    drifting = [_landing(0.1, 3.2 + 0.2 * k) for k in range(5)]
    assert held(drifting) == [1.9] * 5


def _landing(pitch: float, vx: float):
    """A landing state of that pitch (rad) and forward speed (m/s)."""
    q, v = (0.0, 0.5, pitch, 0.3), (vx, -1.0, 2.0, 0.0)
    return FigureState(0.0, q, v, 0.0, 0.5, vx, -1.0, 0.0, pitch, 0.3)


def test_recovery_scores_are_the_same_on_the_workers_as_in_this_process(c1, library):
    """The fit's evaluations go through ``Runner.map``: where they run changes nothing."""
    hop, lib = library
    space = make_skill("hop", c1).space
    moves = [space.from_unit(np.full(space.dim, 0.5))] * recovery.TRANSITIONS
    model = recovery.RecoveryModel(moves, lib, 1.0)
    sim = Simulator(c1, timestep=DEFAULT_TIMESTEP)
    finder = gait_search.GaitFinder(sim, hop)
    landings = [finder.steady(v) for v in (lib.speeds[0], lib.learned_top)]
    items = [(model.to_dict(), s) for s in landings]
    serial = make_runner(c1, DEFAULT_TIMESTEP, 1).map(recovery._held_out, items)
    pool = make_runner(c1, DEFAULT_TIMESTEP, 2)
    try:
        assert pool.map(recovery._held_out, items) == serial
    finally:
        pool.close()
    assert all(0 <= h <= recovery.FIT_HOPS + 1 for h in serial)


def test_a_recovery_of_the_earlier_kind_is_refused_by_name():
    """A run learned before the transition hops keeps R as hop speeds per landing state."""
    from acrocur.skill_model import ModelError, model_from_dict

    old = {"kind": "recovery", "skill": "recovery", "speeds": [0.5], "states": [], "hops": []}
    with pytest.raises(ModelError, match="earlier kind"):
        model_from_dict({**old, "trial_ids": []})
