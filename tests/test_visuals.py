"""Replay, strobe pictures, videos and report plots, on a real learned run."""

from __future__ import annotations

import dataclasses
import json
import shutil

import imageio.v3 as iio
import numpy as np
from click.testing import CliRunner
from conftest import learn_small

from acrocur import replay as replay_mod
from acrocur.cli import cli
from acrocur.experience_log import connect
from acrocur.render import VIDEO_FPS, VIDEO_SIZE, pose_indices
from acrocur.replay import Motion

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _ids(run, sql):
    con = connect(run)
    try:
        return [r[0] for r in con.execute(sql).fetchall()]
    finally:
        con.close()


def _invoke(*args):
    return CliRunner().invoke(cli, [str(a) for a in args], catch_exceptions=False)


def test_replay_reproduces_random_logged_trials_bit_for_bit(learned_run):
    ids = _ids(learned_run, "SELECT trial_id FROM experiences ORDER BY hash(trial_id) LIMIT 40")
    for trial_id in ids:
        r = replay_mod.replay(learned_run, trial_id)
        assert r.difference is None, (trial_id, r.difference)
        assert r.replayed.landings == r.stored.landings


def test_replay_json_gives_the_stored_and_the_replayed_outcome(learned_run):
    trial_id = _ids(learned_run, "SELECT min(trial_id) FROM experiences WHERE success")[0]
    result = _invoke("replay", learned_run, trial_id, "--json")
    assert result.exit_code == 0, result.output
    doc = json.loads(result.output)
    assert doc["identical"] is True and doc["difference"] is None
    assert doc["stored"] == doc["replayed"] and doc["stored"]["success"] is True


def test_replay_of_an_unknown_trial_is_an_error(learned_run):
    result = _invoke("replay", learned_run, 10**9)
    assert result.exit_code == 1 and "has no trial" in result.output


def test_a_changed_body_file_is_caught_and_the_stored_copy_still_replays(tmp_path, c1):
    body = tmp_path / "mybody.toml"
    shutil.copy(c1.source, body)
    run = learn_small(tmp_path / "run", morphology=str(body), trials=40)
    trial_id = _ids(run, "SELECT min(trial_id) FROM experiences")[0]
    assert _invoke("replay", run, trial_id).exit_code == 0
    body.write_text(body.read_text().replace("mass = 5.0", "mass = 5.5", 1))
    result = _invoke("replay", run, trial_id)
    assert result.exit_code == 1
    assert "does not replay: body" in result.output and "digest" in result.output
    assert _invoke("replay", run, trial_id, "--stored-body").exit_code == 0


def test_a_changed_outcome_is_reported_as_the_first_difference(learned_run):
    r = replay_mod.replay(learned_run, 0)
    changed = dataclasses.replace(r.stored, steps=r.stored.steps + 1)
    assert replay_mod.first_difference(changed, r.replayed).startswith("steps: stored")


def _shortest(run, success: bool):
    return _ids(
        run,
        f"SELECT trial_id FROM experiences WHERE success = {str(success).lower()} "
        "ORDER BY sim_time LIMIT 1",
    )[0]


def test_replay_draws_a_strobe_picture_and_renders_a_video(learned_run, tmp_path):
    trial_id = _shortest(learned_run, success=False)  # a fall: a short video
    png, mp4 = tmp_path / "trial.png", tmp_path / "trial.mp4"
    result = _invoke("replay", learned_run, trial_id, "--strobe", png, "--video", mp4)
    assert result.exit_code == 0, result.output
    assert png.read_bytes()[:8] == PNG_MAGIC
    image = iio.imread(png)
    assert image.shape[1] >= 700 and image.shape[0] >= 300  # wide: the motion runs along x
    assert image[..., :3].std() > 10  # not a blank canvas
    frames = iio.imread(mp4, plugin="pyav") if _has_pyav() else np.stack(list(_frames(mp4)))
    sim_time = replay_mod.replay(learned_run, trial_id).stored.sim_time
    assert frames.shape[1:3] == (VIDEO_SIZE[1], VIDEO_SIZE[0])
    assert abs(len(frames) - (int(sim_time * VIDEO_FPS) + 1)) <= 1  # real time
    assert frames.std() > 5 and np.abs(frames[-1].astype(int) - frames[0]).mean() > 0.5


def _has_pyav() -> bool:
    try:
        import av  # noqa: F401
    except ImportError:
        return False
    return True


def _frames(path):
    import imageio.v2 as imageio

    with imageio.get_reader(path) as reader:
        yield from reader


def test_query_simulate_draws_the_answer(learned_run, tmp_path):
    png = tmp_path / "q.png"
    result = _invoke("query", learned_run, "hop", "--speed", 0.8, "--simulate", "--strobe", png)
    assert result.exit_code == 0, result.output
    assert png.read_bytes()[:8] == PNG_MAGIC and iio.imread(png).shape[1] >= 700


def test_pictures_are_refused_before_anything_runs_when_they_cannot_be_written(
    learned_run, tmp_path
):
    no_sim = _invoke("query", learned_run, "hop", "--speed", 0.8, "--strobe", tmp_path / "a.png")
    assert no_sim.exit_code == 1 and "--simulate" in no_sim.output
    bad = _invoke("replay", learned_run, 0, "--strobe", tmp_path / "missing" / "a.png")
    assert bad.exit_code == 1 and "does not exist" in bad.output
    wrong = _invoke("replay", learned_run, 0, "--video", tmp_path / "a.gif")
    assert wrong.exit_code == 1 and ".mp4" in wrong.output
    assert list(tmp_path.iterdir()) == []


def test_strobe_poses_are_regular_and_include_both_ends():
    motion = Motion(np.arange(0, 2.0, 0.0005), np.zeros((4000, 4)))
    idx = pose_indices(motion)
    assert idx[0] == 0 and idx[-1] == 3999
    gaps = np.diff(motion.times[idx[:-1]])
    assert 40 <= len(idx) <= 52 and np.ptp(gaps) <= 0.0005 + 1e-9  # within one sample


def test_report_plots_are_real_pngs_with_their_names(learned_run, tmp_path):
    result = _invoke("report", learned_run, "--plots", tmp_path / "plots")
    assert result.exit_code == 0, result.output
    names = sorted(p.name for p in (tmp_path / "plots").glob("*.png"))
    assert names == ["hop-coverage.png", "hop-success.png", "throughput.png"]
    for name in names:
        image = iio.imread(tmp_path / "plots" / name)
        assert image.shape[0] >= 250 and image.shape[1] >= 700 and image.std() > 10
