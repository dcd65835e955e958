"""The flip: its seed turns the figure once onto its foot; its trials carry the hop model they
recover with, the log keeps that model by digest, and replay finds it again."""

from __future__ import annotations

import json
import math

import pytest
from conftest import full_turns_before, learn_small

from acrocur import curriculum_plan, replay, run_models, skill_model
from acrocur.experience_log import CONTEXTS, connect, model_text, read_batches
from acrocur.mjcf import DEFAULT_TIMESTEP
from acrocur.physics import folded
from acrocur.recovery import RECOVERY_HOPS
from acrocur.simulator import Simulator
from acrocur.skills import make_skill
from acrocur.skills.flip import FULL_TURN_SLACK
from acrocur.skills.sequence import LEANING, UPRIGHT, stood
from acrocur.trial import TrialSpec


def test_the_seed_flip_turns_once_and_lands_on_the_foot(c1, learned_run):
    flip = make_skill("flip", c1)
    hop = skill_model.load(learned_run, "hop")
    spec = TrialSpec(
        0, "flip", "test", flip.seed_action(), context=(("hop", model_text(hop.to_dict())),)
    )
    out = flip.run_trial(Simulator(c1, timestep=DEFAULT_TIMESTEP), spec)
    assert abs(abs(out.achieved["turn"]) - 2 * math.pi) < FULL_TURN_SLACK
    assert 1.0 < out.achieved["length"] < 2.7 and out.achieved["height"] > 1.2
    assert "recovery_speed" in out.achieved  # the hops that follow were tried, from R(s)
    lo, hi = hop.verified
    assert lo <= out.achieved["recovery_speed"] <= hi


def test_a_flip_trial_without_a_hop_model_is_refused(c1):
    flip = make_skill("flip", c1)
    with pytest.raises(KeyError, match="no hop model"):
        flip.run_trial(
            Simulator(c1, timestep=DEFAULT_TIMESTEP), TrialSpec(7, "flip", "x", flip.seed_action())
        )


def test_flip_trials_carry_the_runs_hop_model_and_the_log_keeps_it_by_digest(hop_and_flip_run):
    hop_text = run_models.context_text(skill_model.load(hop_and_flip_run, "hop"))
    con = connect(hop_and_flip_run)
    try:
        digests = con.execute(
            "SELECT skill, list(DISTINCT context ORDER BY context) FROM experiences "
            "GROUP BY ALL ORDER BY 1"
        ).fetchall()
    finally:
        con.close()
    by_skill = dict(digests)
    assert by_skill["hop"] == [None]  # hop calls on nothing
    # the flip's trials before its own R was fitted, and those after
    assert len(by_skill["flip"]) == 2
    for digest in by_skill["flip"]:
        stored = json.loads((hop_and_flip_run / CONTEXTS / f"{digest}.json").read_text())
        assert model_text(stored["hop"]) == hop_text
    flips = [
        s
        for specs, _ in read_batches(hop_and_flip_run).values()
        for s in specs
        if s.skill == "flip"
    ]
    assert flips and all(s.model_json("hop") == hop_text for s in flips)


def test_a_quarter_into_its_explore_the_flip_fits_its_own_recovery_from_its_landings(
    hop_and_flip_run,
):
    """The flips before it recovered by the rule, the flips from its first trial on with it;
    it was fitted on full-turn flip landings only, and the model's anchors all come after it
    (an anchor that hopped on after the rule may fall after the R)."""
    from acrocur import recovery

    path = run_models.recovery_path(hop_and_flip_run, "flip", own=True)
    r = recovery.RecoveryModel.from_dict(json.loads(path.read_text()))
    batches = read_batches(hop_and_flip_run)
    flips = [
        (s, o)
        for specs, outs in batches.values()
        for s, o in zip(specs, outs, strict=True)
        if s.skill == "flip"
    ]
    explore = [s for s, _ in flips if s.phase == "explore"]
    first = r.first_trial
    before = [s for s in explore if s.trial_id < first]
    assert before and len(before) < len(explore) / 2
    for s, _ in flips:
        names = [n for n, _ in s.context]
        assert ("recovery-flip" in names) == (s.trial_id >= first), s.trial_id
    turned = full_turns_before(flips, first)
    assert len(r.trial_ids) >= recovery.MIN_FIT_LANDINGS and set(r.trial_ids) <= turned
    # fitted over the 5 recovery hops a flip trial is judged by
    assert r.hops == recovery.RECOVERY_HOPS and max(r.held_out) <= r.hops + 1
    assert r.to_dict() == recovery.RecoveryModel.from_dict(r.to_dict()).to_dict()
    model = skill_model.load(hop_and_flip_run, "flip")
    assert f"trial_id >= {first}" in model.query
    assert all(a.trial_id >= first for a in model.anchors)


def test_a_flip_whose_recovery_hops_land_leaning_over_is_a_fall(hop_and_flip_run):
    """Every flip trial that lands all its recovery hops succeeds exactly when the last landing
    leaves the leg within UPRIGHT of vertical; the others fail as leaning, at recovery hop 5.
    Each keeps that lean as its measure ``lean``, and only those trials have one."""
    con = connect(hop_and_flip_run)
    try:
        rows = con.execute(
            "SELECT e.success, e.failure, l.pitch, e.measures['lean'] FROM experiences e "
            "JOIN landings l ON l.trial_id = e.trial_id AND l.landing = e.landings "
            "WHERE e.skill = 'flip' AND e.landings = 1 + ?",
            [RECOVERY_HOPS],
        ).fetchall()
        (others,) = con.execute(
            "SELECT count(*) FILTER (measures['lean'] IS NOT NULL) FROM experiences "
            "WHERE skill = 'flip' AND landings < 1 + ?",
            [RECOVERY_HOPS],
        ).fetchone()
    finally:
        con.close()
    assert others == 0
    assert all(measure == pytest.approx(abs(folded(pitch))) for _, _, pitch, measure in rows)
    leans = [(ok, why, abs(folded(pitch))) for ok, why, pitch, _ in rows]
    upright = [lean for ok, _, lean in leans if ok]
    leaning = [(why, lean) for ok, why, lean in leans if not ok]
    assert upright and leaning  # the run's flips do both
    assert max(upright) <= UPRIGHT
    assert all(why == f"{LEANING} in recovery hop {RECOVERY_HOPS}" for why, _ in leaning)
    assert min(lean for _, lean in leaning) > UPRIGHT


def test_the_hop_roll_ranks_a_lean_failure_by_how_far_it_leans(c1, hop_and_flip_run):
    """``sequence.stood``, the rank the hop-roll's searches give a failure: a trial that ends
    upright counts the landings it stood; one that ends leaning counts less, the further it
    leans, and still more than any that fell a landing sooner. The other skills rank by the
    landings alone. The trials are the run's flips, read back from the log (a run with rolls
    takes ten times as long)."""
    outcomes = [
        out
        for specs, outs in read_batches(hop_and_flip_run, with_landings=False).values()
        for spec, out in zip(specs, outs, strict=True)
        if spec.skill == "flip" and out.n_landings == 1 + RECOVERY_HOPS
    ]
    upright = [o for o in outcomes if o.success]
    leaning = sorted((o for o in outcomes if not o.success), key=lambda o: o.achieved["lean"])
    assert upright and len(leaning) > 1
    assert all(stood(o) == 1 + RECOVERY_HOPS for o in upright)
    ranks = [stood(o) for o in leaning]
    assert all(RECOVERY_HOPS < r < 1 + RECOVERY_HOPS for r in ranks)
    assert ranks == sorted(ranks, reverse=True) and ranks[0] > ranks[-1]
    roll, flip = make_skill("hop-roll", c1), make_skill("flip", c1)
    assert [roll.stood(o) for o in leaning] == ranks
    assert all(flip.stood(o) == o.n_landings for o in leaning)


def test_flip_trials_replay_bit_for_bit_with_their_stored_hop_model(hop_and_flip_run):
    con = connect(hop_and_flip_run)
    try:
        ids = [
            r[0]
            for r in con.execute(
                "SELECT trial_id FROM experiences WHERE skill = 'flip' "
                "ORDER BY hash(trial_id) LIMIT 8"
            ).fetchall()
        ]
    finally:
        con.close()
    for trial_id in ids:
        assert replay.replay(hop_and_flip_run, trial_id).difference is None


def test_the_flip_has_a_model_and_a_report_entry(hop_and_flip_run):
    from acrocur import report

    doc = report.build(hop_and_flip_run)
    assert set(doc["skills"]) == {"hop", "flip"}
    assert sum(doc["skills"]["flip"]["trials"].values()) == 240
    assert doc["skills"]["flip"]["paper"] == {"length": [1.6, 2.6]}


def test_a_curriculum_whose_flip_does_not_use_hop_is_refused(tmp_path):
    plan = tmp_path / "c.toml"
    plan.write_text('[[skill]]\nname = "hop"\nshare = 1\n[[skill]]\nname = "flip"\nshare = 1\n')
    with pytest.raises(curriculum_plan.CurriculumError, match="flip needs hop"):
        curriculum_plan.load_plan(plan)
    plan.write_text('[[skill]]\nname = "flip"\nuses = ["hop"]\nshare = 1\n')
    with pytest.raises(curriculum_plan.CurriculumError, match="not learned before it"):
        curriculum_plan.load_plan(plan)


def test_learning_flip_without_hop_in_the_run_is_refused():
    with pytest.raises(curriculum_plan.CurriculumError, match="--skills hop,flip"):
        curriculum_plan.select(curriculum_plan.load_plan(), ["flip"])


def test_a_flip_whose_hop_has_no_verified_range_is_not_attempted_and_the_report_says_so(tmp_path):
    from acrocur import report

    run = learn_small(tmp_path / "tiny", skills=["hop", "flip"], trials=20, seed=5)
    flip = report.build(run)["skills"]["flip"]
    assert flip["total"] == 0 and flip["status"] == "not attempted: needs hop"
    assert "not attempted: needs hop" in report.format_table(report.build(run))


def test_report_plots_skip_a_skill_that_was_not_attempted(tmp_path):
    from acrocur.plots import write_plots

    run = learn_small(tmp_path / "tiny", skills=["hop", "flip"], trials=20, seed=5)
    names = sorted(p.name for p in write_plots(run, tmp_path / "plots"))
    assert names == ["hop-coverage.png", "hop-success.png", "throughput.png"]


def test_a_flip_trial_is_drawn_and_rendered(hop_and_flip_run, tmp_path):
    import imageio.v2 as imageio
    import imageio.v3 as iio
    from click.testing import CliRunner

    from acrocur.cli import cli
    from acrocur.render import VIDEO_FPS, VIDEO_SIZE

    con = connect(hop_and_flip_run)
    try:
        trial_id, sim_time = con.execute(
            "SELECT trial_id, sim_time FROM experiences WHERE skill = 'flip' AND success "
            "ORDER BY trial_id LIMIT 1"
        ).fetchone()
    finally:
        con.close()
    png, mp4 = tmp_path / "flip.png", tmp_path / "flip.mp4"
    args = [
        "replay",
        str(hop_and_flip_run),
        str(trial_id),
        "--strobe",
        str(png),
        "--video",
        str(mp4),
    ]
    result = CliRunner().invoke(cli, args)
    assert result.exit_code == 0, result.output
    image = iio.imread(png)
    assert image.shape[1] >= 700 and image[..., :3].std() > 10
    with imageio.get_reader(mp4) as reader:
        frames = [f for f in reader]
    assert frames[0].shape[:2] == (VIDEO_SIZE[1], VIDEO_SIZE[0])
    assert abs(len(frames) - (int(sim_time * VIDEO_FPS) + 1)) <= 1


def test_a_skill_with_successes_but_no_model_is_reported_as_such(hop_and_flip_run, tmp_path):
    """Without its model file: hop, which the run went on past, says its successes gave none;
    the flip, the run's last skill, that none is there yet."""
    import shutil

    from acrocur import report

    run = shutil.copytree(hop_and_flip_run, tmp_path / "run")
    for name in ("hop", "flip"):
        skill_model.model_path(run, name).unlink()
    skills = report.build(run)["skills"]
    hop, flip = skills["hop"], skills["flip"]
    assert hop["successes"] and flip["successes"]
    assert hop["status"] == f"no model from its {hop['successes']} successes"
    assert flip["status"] == "no model yet"
    assert hop["range"] == {} and hop["reliability"] is None


def test_a_hop_none_of_whose_gaits_settles_leaves_the_flip_recovering_by_the_rule(
    tmp_path, monkeypatch
):
    """As on C5 (seed 1), whose firm-ground hops of 0.05-0.49 m/s have no gait that settles:
    no R can be fitted, and the run goes on, every flip recovering by the rule."""
    from acrocur import gait_search, gaits

    def no_gait(sim, hop, **kw):
        raise gaits.NoGait("the hop model has no gait that settles within its verified range")

    monkeypatch.setattr(gait_search, "build", no_gait)
    run = learn_small(tmp_path / "nogait", skills=["hop", "flip"], trials=480)
    flips = [s for specs, _ in read_batches(run).values() for s in specs if s.skill == "flip"]
    assert len(flips) == 240
    assert all("recovery-flip" not in dict(s.context) for s in flips)
    assert run_models.fitted_recovery_path(run, "flip") is None
    assert not (run / "models" / "gaits.json").exists()
