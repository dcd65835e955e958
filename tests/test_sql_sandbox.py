"""`acrocur sql` reads the run's rows and nothing else: one read-only statement, no file
reachable, every column type in JSON, and the right rows whatever the run folder is called."""

import json
import os
import shutil
import signal
import subprocess
import sys
import time

import pytest
from click.testing import CliRunner

from acrocur.cli import cli
from acrocur.experience_log import batch_files


@pytest.fixture()
def runner():
    return CliRunner()


def _sql(runner, run, query, *more):
    return runner.invoke(cli, ["sql", str(run), query, *more])


def _count(runner, run) -> int:
    result = _sql(runner, run, "SELECT count(*) AS n FROM experiences", "--format", "json")
    assert result.exit_code == 0, result.output
    return json.loads(result.stdout)[0]["n"]


def test_no_file_is_reachable_not_even_duckdbs_temporary_directory(
    runner, learned_run, tmp_path, monkeypatch
):
    # DuckDB allows its temp directory (./.tmp) with external access off, unless it has none
    (tmp_path / ".tmp").mkdir()
    (tmp_path / ".tmp" / "secret.txt").write_text("hidden words")
    monkeypatch.chdir(tmp_path)
    for query in (
        "COPY (SELECT 'x') TO '.tmp/x.csv'",
        "SELECT * FROM read_text('.tmp/secret.txt')",
        "SELECT * FROM glob('.tmp/*')",
        "ATTACH '.tmp/db.duckdb'",
        "SELECT * FROM read_csv('/etc/passwd')",
    ):
        result = _sql(runner, learned_run, query)
        assert result.exit_code != 0, query
        assert "hidden words" not in result.output and "Traceback" not in result.output
    assert sorted(p.name for p in (tmp_path / ".tmp").iterdir()) == ["secret.txt"]


@pytest.mark.parametrize(
    ("query", "says"),
    [
        ("DELETE FROM experiences WHERE success; SELECT avg(success::int) FROM experiences", "2"),
        ("SELECT 1; SELECT 2", "not 2"),
        ("DELETE FROM experiences WHERE success", "DELETE is not a SELECT"),
        ("UPDATE experiences SET success = false", "UPDATE"),
        ("INSERT INTO experiences SELECT * FROM experiences", "INSERT"),
        ("CREATE TABLE t AS SELECT 1", "CREATE"),
        ("", "not 0"),
        ("  -- only a comment", "not 0"),
    ],
)
def test_one_read_only_statement_or_a_usage_error(runner, learned_run, query, says):
    before = _count(runner, learned_run)
    result = _sql(runner, learned_run, query)
    assert result.exit_code == 2 and says in result.output, result.output
    assert "Traceback" not in result.output
    assert _count(runner, learned_run) == before


def test_explain_and_describe_are_reads(runner, learned_run):
    for query in ("EXPLAIN SELECT * FROM experiences", "DESCRIBE experiences"):
        assert _sql(runner, learned_run, query).exit_code == 0, query


def test_json_carries_every_column_of_the_tables_and_every_sql_type(runner, learned_run):
    result = _sql(runner, learned_run, "SELECT * FROM experiences", "--format", "json")
    assert result.exit_code == 0, result.output
    rows = json.loads(result.stdout)
    assert len(rows) == _count(runner, learned_run)
    assert isinstance(rows[0]["created_at"], str) and "T" in rows[0]["created_at"]
    result = _sql(runner, learned_run, "SELECT * FROM landings LIMIT 3", "--format", "json")
    assert result.exit_code == 0, result.output
    query = (
        "SELECT TIMESTAMP '2026-01-02 03:04:05' AS ts, DATE '2026-01-02' AS d, "
        "TIME '12:30:00' AS t, 1.25::DECIMAL(5, 2) AS dec, "
        "'3a53c7c5-3a68-4449-aa68-e3576fc2f4ac'::UUID AS u, 'ab'::BLOB AS b, "
        "INTERVAL 90 SECOND AS i, 'nan'::DOUBLE AS nan"
    )
    result = _sql(runner, learned_run, query, "--format", "json")
    assert result.exit_code == 0, result.output
    assert json.loads(result.stdout) == [
        {
            "ts": "2026-01-02T03:04:05",
            "d": "2026-01-02",
            "t": "12:30:00",
            "dec": 1.25,
            "u": "3a53c7c5-3a68-4449-aa68-e3576fc2f4ac",
            "b": "6162",
            "i": 90.0,
            "nan": None,
        }
    ]


def test_json_refuses_columns_of_one_name_the_table_shows_both(runner, learned_run):
    result = _sql(runner, learned_run, "SELECT 1 AS a, 2 AS a", "--format", "json")
    assert result.exit_code == 1 and "'a'" in result.output and "AS" in result.output
    result = _sql(runner, learned_run, "SELECT 1 AS a, 2 AS a", "--format", "csv")
    assert result.exit_code == 0 and result.stdout.splitlines() == ["a,a", "1,2"]


def test_a_run_folder_named_with_glob_characters_reads_its_own_rows(runner, learned_run, tmp_path):
    odd = tmp_path / "br[1]"
    shutil.copytree(learned_run, odd)
    # beside it, a folder the glob br[1] would match, with fewer batches
    other = tmp_path / "br1"
    shutil.copytree(learned_run, other)
    for path in batch_files(other)[1:]:
        path.unlink()
    assert _count(runner, other) < _count(runner, learned_run)
    assert _count(runner, odd) == _count(runner, learned_run)
    report = runner.invoke(cli, ["report", str(odd), "--json"])
    assert report.exit_code == 0, report.output
    assert json.loads(report.stdout)["trials"] == _count(runner, learned_run)
    for name in ("a*b", "q?x", "seed=7"):  # a key=value name is not a column either
        folder = tmp_path / name
        shutil.copytree(learned_run, folder)
        result = _sql(runner, folder, "SELECT * FROM experiences LIMIT 1", "--format", "json")
        assert result.exit_code == 0, result.output
        assert set(json.loads(result.stdout)[0]) == set(
            json.loads(
                _sql(
                    runner, learned_run, "SELECT * FROM experiences LIMIT 1", "--format", "json"
                ).stdout
            )[0]
        )
        assert _count(runner, folder) == _count(runner, learned_run)


def test_a_batch_damaged_inside_is_named_by_sql_and_report(runner, learned_run, tmp_path):
    run = tmp_path / "run"
    shutil.copytree(learned_run, run)
    victim = batch_files(run)[0]
    data = bytearray(victim.read_bytes())
    data[8:400] = bytes(392)  # its data pages, not its footer: the file checks pass
    victim.write_bytes(bytes(data))
    for args in (["sql", str(run), "SELECT avg(speed) FROM experiences"], ["report", str(run)]):
        result = runner.invoke(cli, args)
        assert result.exit_code == 1, result.output
        assert str(victim) in result.output and "damaged" in result.output, result.output
        assert "Traceback" not in result.output


def test_ctrl_c_stops_a_long_query_with_one_line(learned_run):
    query = "SELECT count(*) FROM range(1000000000000) t(i) WHERE i % 7 = 3"
    # as from a terminal: a job started in the background (CI's) has SIGINT ignored
    script = (
        "import signal; signal.signal(signal.SIGINT, signal.default_int_handler);"
        "from acrocur.cli import cli; cli()"
    )
    proc = subprocess.Popen(
        [sys.executable, "-c", script, "sql", str(learned_run), query],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    time.sleep(10.0)  # imports, the tables copied in, and the query under way (on a busy machine)
    os.kill(proc.pid, signal.SIGINT)
    try:
        out, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == 130, err
    assert out == ""  # no progress bar in the rows
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
