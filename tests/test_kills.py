"""SIGKILL at random moments, many times over one run: it resumes each time and ends with the
rows of a run that was never killed (spec §10: "a killed run loses at most the trials in
flight"). Ctrl-C and SIGTERM stop it after the batch in flight, and it resumes the same way."""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import duckdb
from test_determinism import landings, rows

from acrocur import learning

KILLS = 20
RUN = dict(morphology="C1", trials=900, skills=["hop"], seed=7, timestep=None)
ARGS = ["--skills", "hop", "--trials", "900", "--seed", "7", "--workers", "2"]
ARGS += ["--robust-requests", "0"]  # the rows are what is checked


def start(run: Path) -> subprocess.Popen:
    # its own session, like a shell job: a kill of the group takes its workers too
    return subprocess.Popen(
        [sys.executable, "-c", "from acrocur.cli import cli; cli()", "learn", str(run), *ARGS],
        start_new_session=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )


def committed(run: Path) -> int:
    return len(list(run.glob("experiences/skill=*/batch-*.parquet")))


def wait_for_a_new_batch(run: Path, p: subprocess.Popen, before: int) -> None:
    deadline = time.monotonic() + 120
    while committed(run) <= before and p.poll() is None:
        assert time.monotonic() < deadline, "no batch written in 2 minutes"
        time.sleep(0.02)


def group_gone(pgid: int, within: float = 10.0) -> bool:
    deadline = time.monotonic() + within
    while time.monotonic() < deadline:
        try:
            os.killpg(pgid, 0)
        except ProcessLookupError:
            return True
        time.sleep(0.05)
    return False


def test_twenty_sigkills_then_resume_give_the_uninterrupted_rows(tmp_path):
    reference = tmp_path / "reference"
    config, entries = learning.plan_run(reference, **RUN)
    learning.learn(reference, config, entries, workers=2, robust_requests=0)

    run = tmp_path / "killed"
    rng = random.Random(2026)
    kills = 0
    while kills < KILLS:
        before = committed(run)
        p = start(run)
        if rng.random() < 0.25:
            time.sleep(rng.uniform(0.05, 1.5))  # while it starts, replays the log, opens workers
        else:
            wait_for_a_new_batch(run, p, before)
            time.sleep(rng.uniform(0.0, 0.4))  # mid-batch, or as the next one is written
        assert p.poll() is None, f"the run ended after {kills} kills; too few trials to kill"
        if kills == 3:
            # the main process alone: its workers must not outlive it
            os.kill(p.pid, signal.SIGKILL)
            p.wait()
            assert group_gone(p.pid), "workers outlived their killed parent"
        else:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()
        kills += 1
    assert committed(run) >= KILLS // 2, "the kills should fall all through the run"

    for sig in (signal.SIGINT, signal.SIGTERM):  # Ctrl-C, and what a shutdown sends
        p = start(run)
        wait_for_a_new_batch(run, p, committed(run))
        os.killpg(p.pid, sig)
        _, err = p.communicate(timeout=120)
        assert p.returncode == 128 + sig, err
        assert f"stopped by {signal.Signals(sig).name}" in err and "resume with" in err, err

    p = start(run)
    _, err = p.communicate(timeout=600)
    assert p.returncode == 0, err

    got = rows(run)
    assert [r[0] for r in got] == list(range(900))  # every trial once, none lost
    assert got == rows(reference)
    assert landings(run) == landings(reference)
    model = (run / "models" / "hop.json").read_text()
    assert model == (reference / "models" / "hop.json").read_text()
    for path in run.rglob("*.parquet"):  # every file whole
        duckdb.sql(f"SELECT count(*) FROM '{path}'").fetchall()
    assert not list(run.rglob(".*.tmp-*"))
