"""Traversals on a learned run: its jumps rehearsed and kept, the planner crossing a terrain or
naming where it failed, every traversal a row of the log, and the command line around it."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest
from click.testing import CliRunner

from acrocur import report, terrain, traverse
from acrocur.cli import cli
from acrocur.experience_log import fetch
from acrocur.run_folder import RunError
from acrocur.simulator import Simulator


@pytest.fixture(scope="module")
def jumping_run(hop_flip_skill_run, tmp_path_factory):
    """A run with a jump to traverse with: a copy of conftest's hop-flip run, as traversals
    add to its log."""
    copy = tmp_path_factory.mktemp("runs") / "jumps"
    shutil.copytree(hop_flip_skill_run, copy)
    return copy


@pytest.fixture(scope="module")
def runway(jumping_run):
    return traverse.runway(jumping_run)


def test_a_run_without_a_jump_cannot_traverse(learned_run):
    with pytest.raises(RunError, match="no hop-flip or hop-roll with a verified range"):
        traverse.runway(learned_run)


def test_the_jumps_are_rehearsed_once_and_kept(jumping_run, runway):
    kept = jumping_run / traverse.TRAVERSE_DIR / "jumps.json"
    assert kept.is_file()
    again = traverse.runway(jumping_run)  # read back, not rehearsed again
    assert again.jumps == runway.jumps and again.stride == runway.stride
    assert runway.stride > 0  # m a cruise hop travels forward
    for j in runway.jumps:
        assert j.skill == "hop-flip" and j.landing > 0.5
        assert j.start < 0 < j.landing <= j.end and j.settled <= j.end
        assert len(j.takeoffs) == len(j.works) and j.share >= traverse.RELIABLE


def test_flat_ground_is_crossed_by_hopping_and_logged_as_a_trial(jumping_run, runway):
    course = terrain.Terrain("flat", 8.0)
    result = traverse.run(runway, course)
    s = result.summary
    assert s["success"] and s["reason"] == "crossed" and s["skills"] == []
    assert s["distance"] >= 8.0
    first = traverse.log(jumping_run, result)
    second = traverse.log(jumping_run, traverse.run(runway, course))
    assert (first, second) == (traverse.FIRST_ID, traverse.FIRST_ID + 1)
    rows = fetch(
        jumping_run,
        "SELECT trial_id, batch, success, length, chain FROM experiences "
        "WHERE skill = 'traverse' ORDER BY trial_id",
    )
    assert [r[:3] for r in rows] == [
        (traverse.FIRST_ID, traverse.FIRST_BATCH, True),
        (traverse.FIRST_ID + 1, traverse.FIRST_BATCH + 1, True),
    ]
    assert json.loads(rows[0][4])["terrain"]["length"] == 8.0
    doc = report.build(jumping_run)
    assert doc["traversals"] == {"total": 2, "crossed": 2}
    assert "traverse" not in doc["skills"]  # the curriculum's table holds its own trials only


def test_a_gap_no_jump_crosses_is_named_where_the_figure_fell_in(runway):
    course = terrain.Terrain("moat", 20.0, gaps=(terrain.Gap(6.0, 6.0),))
    s = traverse.run(runway, course).summary
    assert not s["success"]
    assert s["reason"].startswith("landed in gap 1 at 6.00-12.00 m"), s["reason"]
    assert s["distance"] < 12.0


def test_a_traversal_is_the_same_every_time(runway):
    course = terrain.generate(3, "easy", runway.reach())
    a, b = traverse.run(runway, course).summary, traverse.run(runway, course).summary
    assert a == b
    for j in a["skills"]:
        assert set(j) == {"skill", "trial_id", "request", "outcome", "foreseen"}
        assert "take_off" in j["outcome"]


def test_what_the_lookahead_foresees_is_what_then_happens_bit_for_bit(runway):
    course = terrain.generate(3, "easy", runway.reach())
    result = traverse.run(runway, course)
    fired = result.summary["skills"]
    assert fired and all(j["foreseen"] for j in fired), result.summary
    assert result.summary["lookahead_runs"] >= len(fired)
    landings = result.episode.landings
    look = traverse.Lookahead(runway, course)
    by_trial = {j.trial_id: j for j in runway.jumps + runway.spares}
    for j in fired:
        i = next(
            k
            for k, L in enumerate(landings)
            if round(L.state.foot_x, 3) == j["outcome"]["take_off"]
        )
        assert look.succeeds(landings[i].state, by_trial[j["trial_id"]])
        ahead = [(L.state.qpos, L.state.qvel) for L in look.episode.landings]
        assert len(ahead) > 3  # the jump, its recovery and the cruise hops after it
        assert ahead == [(L.state.qpos, L.state.qvel) for L in landings[i + 1 : i + 1 + len(ahead)]]


def test_a_line_up_hop_is_foreseen_where_it_lands_and_refused_into_a_gap(runway):
    sim = Simulator(runway.morph, timestep=runway.timestep)
    start = traverse.takeoffs(sim, runway.gaits, runway.cruise)[0]
    sim.reset(*start[:2])
    state = sim.physics.state()
    flat = traverse.Lookahead(runway, terrain.Terrain("flat", 50.0))
    # faster hops only: the cruise gait may be the library's slowest
    lands = {dv: flat.hop(state, runway.cruise + dv)[0][0].foot_x for dv in (0.0, 0.3, 0.6)}
    assert len(set(lands.values())) == 3  # m: a hop at another speed moves the landing

    # the same hop, really taken, lands where it was foreseen
    def one_hop(landing, k):
        return runway.gaits.hop_at(runway.cruise, state) if k == 0 else None

    sim.reset(*start[:2])
    assert sim.run(one_hop).landings[0].state.foot_x == lands[0.0]
    x = lands[0.0]
    moat = terrain.Terrain("moat", 50.0, gaps=(terrain.Gap(x - 0.3, 0.6),))
    assert traverse.Lookahead(runway, moat).hop(state, runway.cruise) == ([], False)
    # and the cruise hops after it, a stride apart
    landings, fell = flat.hop(state, runway.cruise, then=3)
    assert len(landings) == 4 and not fell
    assert landings[0].foot_x == lands[0.0]


def test_the_command_prints_one_json_document_and_refuses_bad_input(jumping_run, tmp_path):
    course = tmp_path / "course.toml"
    course.write_text(terrain.Terrain("flat", 6.0).to_toml())
    out = CliRunner().invoke(
        cli, ["traverse", str(jumping_run), "--terrain", str(course), "--json"]
    )
    assert out.exit_code == 0, out.output
    doc = json.loads(out.output)
    assert {"success", "distance", "skills", "reason", "terrain", "trial_id"} <= set(doc)
    before = fetch(jumping_run, "SELECT count(*) FROM experiences")[0][0]
    bad = tmp_path / "bad.toml"
    bad.write_text("length = 6.0\n[[gap]]\nstart = 3.0\n")
    out = CliRunner().invoke(cli, ["traverse", str(jumping_run), "--terrain", str(bad)])
    assert out.exit_code == 1 and "gap 1: width (m) is missing" in out.output
    out = CliRunner().invoke(cli, ["traverse", str(jumping_run)])
    assert out.exit_code == 2 and "--terrain FILE or --seed S" in out.output
    assert fetch(jumping_run, "SELECT count(*) FROM experiences")[0][0] == before  # nothing logged


def test_replay_names_a_traversal_rather_than_re_running_it(jumping_run, runway):
    trial = traverse.log(jumping_run, traverse.run(runway, terrain.Terrain("flat", 5.0)))
    out = CliRunner().invoke(cli, ["replay", str(jumping_run), str(trial)])
    assert out.exit_code == 1 and f"trial {trial} is a traversal" in out.output


def test_a_jump_that_settles_back_behind_its_landing_is_checked_to_its_far_edge():
    """A recovery may settle behind the landing (a hop back): ground the figure comes down on
    beyond where it settled is still ground it needs, so a gap there refuses the jump."""
    from types import SimpleNamespace

    from acrocur.traverse.planner import MARGIN, Planner

    start, n = -0.2, 65  # bins of BIN m: the motion spans -0.2 to 1.1 m
    xs = start + (np.arange(n) + 0.5) * traverse.BIN
    on_ground = (xs < 0.1) | ((xs > 0.85) & (xs < 1.1))  # the take-off, the landing, the hop back
    low = [0.0 if g else 1.0 for g in on_ground]
    jump = traverse.Jump("hop-flip", 1, {}, [], start, low, landing=1.0, settled=0.9)
    assert jump.end == pytest.approx(start + n * traverse.BIN)
    gap = terrain.Gap(1.02, 0.06)  # past settled + MARGIN, under the landing's foot
    assert gap.start > jump.settled + MARGIN
    planner = SimpleNamespace(terrain=terrain.Terrain("moat", 20.0, gaps=(gap,)))
    assert Planner.room(planner, jump, 0.0) < 0
    clear = SimpleNamespace(terrain=terrain.Terrain("flat", 20.0))
    assert Planner.room(clear, jump, 0.0) == float("inf")
