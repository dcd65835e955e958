"""Overnight runs that survive anything: faults, bad files, a second writer, a bad physics state.

Each test breaks a real run folder the way a night can (a full disk, a truncated or foreign
Parquet file, another run's batch, a second ``acrocur learn``) and checks that the command names
the problem, changes nothing on disk, and that the run, once the problem is gone, resumes to the
same rows as a run that never met it. The kill test is in ``test_kills.py``.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import duckdb
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from click.testing import CliRunner
from conftest import SMALL_RUN
from test_determinism import landings, rows

from acrocur.cli import cli
from acrocur.run_lock import RunLock
from acrocur.runner import SerialRunner
from acrocur.simulator import Simulator
from acrocur.trial import TrialSpec

# as conftest.learn_small learns the reference run: robust reliability not measured
LEARN = ["--skills", "hop", "--trials", str(SMALL_RUN["trials"]), "--seed", str(SMALL_RUN["seed"])]
LEARN += ["--robust-requests", "0"]


@pytest.fixture
def runner():
    return CliRunner()


def snapshot(run: Path) -> list:
    return sorted(
        (p.relative_to(run), p.stat().st_size, p.stat().st_mtime_ns) for p in run.rglob("*")
    )


def fails(runner, args, *patterns) -> str:
    result = runner.invoke(cli, args)
    assert result.exit_code == 1, result.output
    for pattern in patterns:
        assert pattern in result.output, result.output
    return result.output


def resumes_to_reference(runner, run: Path, reference: Path) -> None:
    result = runner.invoke(cli, ["learn", str(run), *LEARN])
    assert result.exit_code == 0, result.output
    assert rows(run) == rows(reference)
    assert landings(run) == landings(reference)
    assert (run / "models" / "hop.json").read_text() == (
        reference / "models" / "hop.json"
    ).read_text()
    assert not list(run.rglob(".*.tmp-*"))


def first_batches(reference: Path, folder: Path, n: int) -> Path:
    """A copy of ``reference`` cut back to its first ``n`` batches: a run stopped early (its
    hop model kept, as a run of a later round would have one, so ``query`` has one to ask)."""
    shutil.copytree(reference, folder)
    for table in ("experiences", "landings"):
        for path in sorted((folder / table).glob("skill=*/batch-*.parquet"))[n:]:
            path.unlink()
    return folder


# --- bad files ---------------------------------------------------------------------------------
def test_a_truncated_batch_is_named_refused_and_once_moved_away_simulated_again(
    runner, learned_run, tmp_path
):
    run = tmp_path / "run"
    shutil.copytree(learned_run, run)
    victim = sorted((run / "experiences").glob("skill=hop/batch-*.parquet"))[3]
    data = victim.read_bytes()
    victim.write_bytes(data[: len(data) // 2])
    before = snapshot(run)
    fails(runner, ["learn", str(run), *LEARN], str(victim), "truncated", "Move them out")
    fails(runner, ["sql", str(run), "SELECT count(*) FROM experiences"], str(victim))
    fails(runner, ["report", str(run)], str(victim))
    assert snapshot(run) == before
    victim.rename(tmp_path / victim.name)  # what the message says to do
    resumes_to_reference(runner, run, learned_run)


@pytest.mark.parametrize(
    "name", ["skill=hop/batch-000099.parquet", "skill=hop/notes.parquet", "stray.csv"]
)
def test_a_foreign_file_in_the_tables_is_named_and_never_read_as_trials(
    runner, learned_run, tmp_path, name
):
    run = tmp_path / "run"
    shutil.copytree(learned_run, run)
    foreign = run / "experiences" / name
    pq.write_table(pa.table({"trial_id": [10**6], "speed": [9.9]}), foreign)
    before = snapshot(run)
    fails(runner, ["learn", str(run), *LEARN], str(foreign))
    fails(runner, ["sql", str(run), "SELECT max(speed) FROM experiences"], str(foreign))
    assert snapshot(run) == before
    foreign.unlink()
    resumes_to_reference(runner, run, learned_run)


def test_a_batch_of_another_run_is_refused(runner, learned_run, tmp_path):
    other = tmp_path / "other"
    shutil.copytree(learned_run, other)
    (other / "run.toml").write_text(
        (other / "run.toml").read_text().replace("seed = 3", "seed = 4")
    )
    run = tmp_path / "run"
    shutil.copytree(learned_run, run)
    # a batch of the other seed's run, copied in under a number this run has not used
    table = pq.read_table(sorted((other / "experiences").glob("skill=hop/*.parquet"))[0])
    table = table.set_column(1, "run_id", pa.array(["0123456789ab"] * len(table)))
    pq.write_table(table, run / "experiences" / "skill=hop" / "batch-000500.parquet")
    fails(runner, ["learn", str(run), *LEARN], "batch-000500.parquet", "rows of another run")


# --- faults while writing ------------------------------------------------------------------------
def _mount_tmpfs(folder: Path, options: str) -> bool:
    folder.mkdir(parents=True, exist_ok=True)
    done = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(folder)], capture_output=True
    )
    return done.returncode == 0


@pytest.fixture
def small_disk(tmp_path):
    """A 200 KiB file system (a tmpfs), where a 240-trial run (about 900 KiB) fills the disk."""
    disk = tmp_path / "disk"
    if not _mount_tmpfs(disk, "size=200k"):
        pytest.skip("mounting a tmpfs needs root (CAP_SYS_ADMIN); the EFBIG test covers this")
    yield disk
    subprocess.run(["umount", "-l", str(disk)], check=False)


def test_a_full_disk_stops_the_run_with_nothing_half_written_and_it_resumes(
    runner, learned_run, small_disk, tmp_path
):
    run = small_disk / "run"
    output = fails(
        runner, ["learn", str(run), *LEARN], "No space left on device", "resumes the run"
    )
    assert "cannot write" in output
    assert not list(run.rglob(".*.tmp-*"))
    kept = sorted(run.glob("experiences/skill=hop/batch-*.parquet"))
    assert kept, "some batches fit before the disk filled"
    for path in kept:  # every file left is whole
        assert duckdb.sql(f"SELECT count(*) FROM '{path}'").fetchall()[0][0] > 0
    # space is freed (here: the run moves to a roomier disk), and the run goes on
    moved = tmp_path / "moved"
    shutil.copytree(run, moved)
    resumes_to_reference(runner, moved, learned_run)


def test_a_write_beyond_the_file_size_limit_stops_the_run_cleanly(learned_run, tmp_path):
    """The same fault without root: RLIMIT_FSIZE makes the first big write fail (EFBIG)."""
    run = tmp_path / "run"
    script = (
        "import resource, signal, sys;"
        "signal.signal(signal.SIGXFSZ, signal.SIG_IGN);"
        "resource.setrlimit(resource.RLIMIT_FSIZE, (20000, 20000));"
        "from acrocur.cli import cli; sys.exit(cli())"
    )
    done = subprocess.run(
        [sys.executable, "-c", script, "learn", str(run), *LEARN, "--workers", "1"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 1, done.stderr
    assert "cannot write" in done.stderr and "File too large" in done.stderr
    assert not list(run.rglob(".*.tmp-*"))
    resumes_to_reference(CliRunner(), run, learned_run)


def test_an_unwritable_run_folder_is_an_error_naming_it(runner, tmp_path):
    folder = tmp_path / "ro"
    if os.geteuid() == 0:
        if not _mount_tmpfs(folder, "ro,size=64k"):
            pytest.skip("as root, a read-only folder needs a read-only mount")
    else:
        folder.mkdir()
        folder.chmod(0o555)
    try:
        fails(runner, ["learn", str(folder / "run"), *LEARN], "cannot write", str(folder / "run"))
        assert not any(folder.iterdir())
    finally:
        if os.geteuid() == 0:
            subprocess.run(["umount", "-l", str(folder)], check=False)


# --- one writer ----------------------------------------------------------------------------------
def test_a_second_learn_is_refused_while_readers_keep_working(runner, learned_run, tmp_path):
    run = first_batches(learned_run, tmp_path / "run", 3)
    writer = subprocess.Popen(
        [sys.executable, "-c", "from acrocur.cli import cli; cli()", "learn", str(run), *LEARN],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        deadline = time.monotonic() + 60
        while not (run / ".lock").exists() or not (run / ".lock").read_text():
            assert time.monotonic() < deadline and writer.poll() is None
            time.sleep(0.05)
        fails(runner, ["learn", str(run), *LEARN], "is being written by acrocur learn (pid")
        readers = (
            ["sql", str(run), "SELECT count(*) FROM experiences"],
            ["report", str(run)],
            ["query", str(run), "hop", "--speed", "0.8", "--simulate", "--json"],
            ["replay", str(run), "0", "--json"],
        )
        for args in readers:
            result = runner.invoke(cli, args)
            assert result.exit_code == 0, (args, result.output)
    finally:
        assert writer.wait(timeout=120) == 0
    assert rows(run) == rows(learned_run)


def test_a_killed_holder_leaves_no_stale_lock(tmp_path):
    holder = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import sys, time; from acrocur.run_lock import RunLock\n"
            "with RunLock(sys.argv[1]):\n    print('held', flush=True); time.sleep(600)",
            str(tmp_path),
        ],
        stdout=subprocess.PIPE,
        text=True,
    )
    assert holder.stdout.readline().strip() == "held"
    with pytest.raises(ValueError, match=r"is being written by acrocur learn \(pid"):
        RunLock(tmp_path).__enter__()
    holder.kill()
    holder.wait()
    with RunLock(tmp_path):  # the kernel dropped the lock with its holder
        pass


def test_a_mismatched_time_step_is_refused_with_the_difference(runner, learned_run, tmp_path):
    run = tmp_path / "run"
    shutil.copytree(learned_run, run)
    before = snapshot(run)
    fails(runner, ["learn", str(run), *LEARN, "--timestep", "0.001"], "timestep 0.0005", "0.001")
    assert snapshot(run) == before


def test_a_resume_under_another_simulator_is_named_and_the_run_keeps_both_versions(
    runner, learned_run, tmp_path
):
    """The same seed gives the same trials only under the same MuJoCo (and numerics): a resume
    under others goes on, with a warning naming them, and the run records both."""
    import json
    import tomllib

    import tomli_w

    from acrocur import run_folder

    run = tmp_path / "run"
    shutil.copytree(learned_run, run)
    doc = tomllib.loads((run / "run.toml").read_text())
    assert doc["versions"] == run_folder.versions()
    assert doc["sessions"][0]["versions"] == run_folder.versions()
    now = run_folder.versions()["mujoco"]
    doc["versions"]["mujoco"] = "3.0.0"  # as if started under another simulator
    (run / "run.toml").write_text(tomli_w.dumps(doc))
    result = runner.invoke(cli, ["learn", str(run), "--trials", "300"])
    assert result.exit_code == 0, result.output
    assert f"was started with other versions (mujoco 3.0.0 → {now})" in result.stderr
    after = tomllib.loads((run / "run.toml").read_text())
    assert after["versions"]["mujoco"] == "3.0.0"  # what the first trials ran under, kept
    assert [s["versions"]["mujoco"] for s in after["sessions"]] == [now, now]
    report = json.loads(runner.invoke(cli, ["report", str(run), "--json"]).stdout)
    assert report["versions"]["mujoco"] == "3.0.0"
    change = f"mujoco 3.0.0 → {now}"
    assert report["versions_changed"] == [f"session 1: {change}", f"session 2: {change}"]
    table = runner.invoke(cli, ["report", str(run)]).stdout
    assert "versions: mujoco 3.0.0" in table and f"session 2: {change}" in table
    # a run from before sessions kept their versions reads as it did
    del doc["sessions"][0]["versions"]
    (run / "run.toml").write_text(tomli_w.dumps(doc))
    report = json.loads(runner.invoke(cli, ["report", str(run), "--json"]).stdout)
    assert report["versions_changed"] == []
    # the same versions: no warning
    again = tmp_path / "again"
    shutil.copytree(learned_run, again)
    result = runner.invoke(cli, ["learn", str(again)])
    assert result.exit_code == 0 and "warning" not in result.stderr


# --- a raised budget ----------------------------------------------------------------------------
def test_a_raised_budget_goes_on_from_the_log(runner, learned_run, tmp_path):
    run = tmp_path / "run"
    shutil.copytree(learned_run, run)
    time.sleep(2.0)  # the night between: not part of the run's wall time
    t0 = time.monotonic()
    result = runner.invoke(cli, ["learn", str(run), "--trials", "400"])
    round_s = time.monotonic() - t0
    assert result.exit_code == 0, result.output
    grown = rows(run)
    assert grown[:240] == rows(learned_run)  # the first round is untouched
    ids = [r[0] for r in grown]
    assert ids == list(range(400))
    result = runner.invoke(cli, ["report", str(run), "--json"])
    import json

    report = json.loads(result.output)
    hop = report["skills"]["hop"]
    assert sum(hop["trials"].values()) == 400
    before = json.loads(runner.invoke(cli, ["report", str(learned_run), "--json"]).output)
    # the wall time grows by the second round's alone, not by the night before it
    assert 0 < report["wall_s"] - before["wall_s"] < round_s
    # the second round explores from the first's successes: no achieve trial more
    assert hop["trials"]["achieve"] == before["skills"]["hop"]["trials"]["achieve"]
    # the same raise made by another command on the same log gives the same rows
    again = tmp_path / "again"
    shutil.copytree(learned_run, again)
    assert runner.invoke(cli, ["learn", str(again), "--trials", "400"]).exit_code == 0
    assert rows(again) == grown


# --- physics faults ------------------------------------------------------------------------------
def test_a_diverging_trial_is_a_failed_trial_and_the_run_goes_on(c1):
    from acrocur.skills import make_skill

    runner = SerialRunner(c1, 0.0005)
    sim: Simulator = runner.evaluator.sim
    seed = make_skill("hop", c1).seed_action()
    specs = [TrialSpec(i, "hop", "explore", seed) for i in range(2)]
    q, v = sim.rest_state()
    spinning = v.copy()
    spinning[-1] = 1e11  # the hip spinning impossibly fast: the state MuJoCo gives up on
    sim._rest = (q, spinning)
    bad = runner.run(specs[:1])[0]
    assert not bad.success and bad.failure.startswith("diverged"), bad.failure
    sim._rest = (q, v)
    after = runner.run(specs[1:])[0]  # the same simulator, after the divergence
    fresh = SerialRunner(c1, 0.0005).run(specs[1:])[0]
    same = lambda o: (o.success, o.failure, o.steps, o.sim_time, o.landings)  # noqa: E731
    assert same(after) == same(fresh) and not (after.failure or "").startswith("diverged")


def test_a_resume_follows_the_curriculum_the_run_was_started_with(runner, learned_run, tmp_path):
    import tomllib

    from acrocur.curriculum_plan import DEFAULT_PLAN, load_plan, plan_as_dicts

    run = tmp_path / "run"
    shutil.copytree(learned_run, run)
    stored = tomllib.loads((run / "run.toml").read_text())["curriculum"]
    assert stored == plan_as_dicts(load_plan(DEFAULT_PLAN))
    other = tmp_path / "other.toml"
    other.write_text(DEFAULT_PLAN.read_text().replace("share = 0.10", "share = 0.20", 1))
    before = snapshot(run)
    fails(runner, ["learn", str(run), "--curriculum", str(other)], "another curriculum")
    assert snapshot(run) == before
