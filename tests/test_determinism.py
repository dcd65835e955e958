"""A seed fixes a run: the same rows whatever the repetition or the number of workers."""

import math

import duckdb
from conftest import learn_small

VOLATILE = {"created_at", "wall_s"}  # wall-clock columns


def rows(run_dir):
    rel = duckdb.sql(
        f"SELECT * FROM read_parquet('{run_dir}/experiences/**/*.parquet', "
        "hive_partitioning = true)"
    )
    columns = [c for c in rel.columns if c not in VOLATILE]
    quoted = ", ".join(f'"{c}"' for c in columns)
    return _comparable(duckdb.sql(f"SELECT {quoted} FROM rel ORDER BY trial_id").fetchall())


def landings(run_dir):
    return _comparable(
        duckdb.sql(
            f"SELECT * FROM '{run_dir}/landings/**/*.parquet' ORDER BY trial_id, landing"
        ).fetchall()
    )


def _comparable(x):
    """Rows with each NaN as a marker: a measure that is NaN (a recovery's speed where it fell
    before it caught a gait) is the same in two runs, but NaN != NaN."""
    if isinstance(x, float) and math.isnan(x):
        return "NaN"
    if isinstance(x, dict):
        return {k: _comparable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return type(x)(_comparable(v) for v in x)
    return x


def test_the_same_command_twice_and_with_one_worker_gives_the_same_rows(learned_run, tmp_path):
    again = learn_small(tmp_path / "again", workers=2)
    serial = learn_small(tmp_path / "serial", workers=1)
    reference = rows(learned_run)
    assert len(reference) == 240
    assert rows(again) == reference
    assert rows(serial) == reference
    assert landings(serial) == landings(learned_run)
    model = (learned_run / "models" / "hop.json").read_text()
    assert (serial / "models" / "hop.json").read_text() == model


def test_another_seed_gives_other_rows(learned_run, tmp_path):
    other = learn_small(tmp_path / "other", seed=4)
    assert rows(other) != rows(learned_run)
