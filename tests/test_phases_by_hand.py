"""The curriculum driven by hand: achieve, explore, generalize as separate commands."""

import io
import json

from click.testing import CliRunner

from acrocur.cli import cli
from acrocur.progress import Progress


def test_the_three_phases_by_hand_build_a_model(tmp_path):
    runner = CliRunner()
    run = str(tmp_path / "byhand")
    learn = ["learn", run, "--skills", "hop", "--trials", "30", "--seed", "5"]
    assert runner.invoke(cli, learn).exit_code == 0
    steps = [("achieve", "20"), ("explore", "64"), ("generalize", "40")]
    outputs = []
    for phase, n in steps:
        result = runner.invoke(cli, [phase, run, "--skill", "hop", "--trials", n])
        assert result.exit_code == 0, result.output
        assert result.stdout.startswith(f"hop {phase}:")
        outputs.append(result.stdout)
        # its progress counts the phase's own trials, not the run's (it showed "94/64")
        counts = [w for w in result.stderr.split() if "/" in w and w.split("/")[0].isdigit()]
        assert counts and all(int(a) <= int(n) for a, _ in (c.split("/") for c in counts))
        if phase != "achieve":  # achieve stops at its first success
            assert counts[-1] == f"{n}/{n}"
    report = json.loads(runner.invoke(cli, ["report", run, "--json"]).stdout)
    achieved = int(outputs[0].split(":")[1].split()[0])
    assert report["trials"] == 30 + achieved + 64 + 40
    assert (tmp_path / "byhand" / "models" / "hop.json").exists()


def test_a_broken_run_toml_is_named(tmp_path):
    runner = CliRunner()
    run = tmp_path / "broken"
    run.mkdir()
    (run / "run.toml").write_text("seed = 1\n")
    result = runner.invoke(cli, ["explore", str(run), "--skill", "hop"])
    assert result.exit_code == 1
    assert "run.toml" in result.stderr and "run_id" in result.stderr
    assert sorted(p.name for p in run.iterdir()) == ["run.toml"]


def test_progress_in_a_pipe_writes_a_line_per_phase_and_at_the_end():
    piped, quiet = io.StringIO(), io.StringIO()  # a StringIO is not a terminal
    on = Progress(100, stream=piped)
    off = Progress(100, stream=quiet, enabled=False)
    for p in (on, off):
        p("hop", "explore", 10, 2)
        p("hop", "explore", 20, 5)  # the same phase within LINE_EVERY: no line
        p("hop", "generalize", 50, 20)
        p("hop", "generalize", 100, 40)  # the end
        p.close()
    lines = piped.getvalue().splitlines()
    assert [line.split()[:2] for line in lines] == [
        ["hop", "explore"],
        ["hop", "generalize"],
        ["hop", "generalize"],
    ]
    assert "100/100 trials" in lines[-1] and "40 ok" in lines[-1] and "trials/s" in lines[-1]
    assert "\r" not in piped.getvalue()
    assert quiet.getvalue() == ""
