"""acrocur bench runs on the real MuJoCo and reports what the throughput issue asks; the speed
itself is the benchmark's to measure, never a test's to assert."""

import json

from click.testing import CliRunner

from acrocur import bench
from acrocur.cli import cli
from acrocur.simulator import Simulator
from acrocur.skills import make_skill


def test_bench_json_has_the_throughput_keys():
    result = CliRunner().invoke(cli, ["bench", "--json", "--trials", "4", "--workers", "2"])
    assert result.exit_code == 0, result.output
    doc = json.loads(result.stdout)
    assert {
        "raw_steps_per_s",
        "trial_steps_per_s",
        "ratio",
        "trials_per_s",
        "workers",
        "realtime_factor",
    } <= set(doc)
    assert doc["workers"] == 2 and set(doc["trials_per_s"]) == {"hop"}
    assert doc["raw_steps_per_s"] > 0 and doc["trial_steps_per_s"] > 0 and doc["ratio"] > 0


def test_the_raw_replay_steps_exactly_the_trials_physics(c1):
    """Bare mj_step through the recorded controls ends where the trial's episode ended."""
    specs = bench.bench_specs(c1, "hop", 3)
    recordings = bench.record(c1, 0.0005, specs)
    sim = Simulator(c1, timestep=0.0005)
    sim.recorder = []
    for spec in specs:
        make_skill("hop", c1).run_trial(sim, spec)
    raw = Simulator(c1, timestep=0.0005)
    for rec, (_, ep) in zip(recordings, sim.recorder, strict=True):
        bench._replay_raw(raw, rec)
        assert rec.steps == ep.steps
        assert tuple(raw.physics.data.qpos) == ep.end.qpos
