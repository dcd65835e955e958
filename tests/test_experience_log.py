import duckdb
import pyarrow.parquet as pq
import pytest

from acrocur.experience_log import ExperienceLog, batch_files, connect, read_batches
from acrocur.runner import SerialRunner
from acrocur.skills import make_skill
from acrocur.trial import TrialSpec


@pytest.fixture(scope="module")
def batch(c1):
    hop = make_skill("hop", c1)
    seed = hop.seed_action()
    specs = [
        TrialSpec(i, "hop", "explore", seed, batch=0, request={"speed": 1.0} if i else {})
        for i in range(3)
    ]
    return specs, SerialRunner(c1, 0.0005).run(specs)


@pytest.fixture()
def run_dir(tmp_path, c1, batch):
    log = ExperienceLog(
        tmp_path, run_id="r1", morphology=c1.name, digest=c1.digest, seed=7, timestep=0.0005
    )
    log.append(0, "hop", *batch)
    return tmp_path


def test_a_batch_is_one_hive_partitioned_file_per_table_and_no_temporary_is_left(run_dir):
    assert [p.relative_to(run_dir).as_posix() for p in batch_files(run_dir)] == [
        "experiences/skill=hop/batch-000000.parquet"
    ]
    assert batch_files(run_dir, "landings")
    assert not [p for p in run_dir.rglob("*") if p.name.startswith(".")]


def test_duckdb_and_pyarrow_read_the_folder_with_no_acrocur_code(run_dir, batch):
    specs, outcomes = batch
    rows = duckdb.sql(
        f"SELECT skill, count(*), sum(success::int) FROM '{run_dir}/experiences/**/*.parquet' "
        "GROUP BY ALL"
    ).fetchall()
    assert rows == [("hop", 3, sum(o.success for o in outcomes))]
    table = pq.read_table(run_dir / "experiences")
    assert table.num_rows == 3 and "skill" in table.column_names
    first = table.slice(0, 1).to_pylist()[0]
    assert first["action"] == specs[0].action.to_list()  # floats exact through Parquet
    assert first["morphology_digest"] and first["seed"] == 7


def test_every_trial_row_holds_what_the_spec_asks(run_dir):
    con = connect(run_dir)
    columns = {r[0] for r in con.execute("DESCRIBE experiences").fetchall()}
    assert {
        "trial_id",
        "run_id",
        "created_at",
        "skill",
        "phase",
        "morphology",
        "morphology_digest",
        "seed",
        "init_speed",
        "action",
        "req_speed",
        "speed",
        "success",
        "failure",
        "landings",
        "sim_time",
        "steps",
        "wall_s",
    } <= columns
    n_landings = con.execute("SELECT sum(landings) FROM experiences").fetchone()[0]
    assert con.execute("SELECT count(*) FROM landings").fetchone()[0] == n_landings


def test_the_log_gives_back_exactly_what_was_written(run_dir, batch):
    specs, outcomes = batch
    back_specs, back_outcomes = read_batches(run_dir)[0]
    assert back_specs == specs
    for a, b in zip(back_outcomes, outcomes, strict=True):
        assert (a.trial_id, a.success, a.failure, a.achieved, a.steps) == (
            b.trial_id,
            b.success,
            b.failure,
            b.achieved,
            b.steps,
        )
        assert a.landings == b.landings


def test_an_empty_run_has_empty_tables(tmp_path):
    con = connect(tmp_path, read_only_sql=True)
    assert con.execute("SELECT count(*) FROM experiences").fetchone() == (0,)


@pytest.mark.parametrize(
    "statement",
    [
        "COPY (SELECT 1) TO '{dir}/escape.csv'",
        "SELECT * FROM read_csv('/etc/passwd')",
        "INSTALL httpfs",
        "LOAD httpfs",
        "ATTACH '{dir}/escape.db'",
        "SET enable_external_access = true",
    ],
)
def test_user_sql_reads_the_run_and_nothing_else(run_dir, tmp_path_factory, statement):
    outside = tmp_path_factory.mktemp("outside")
    con = connect(run_dir, read_only_sql=True)
    with pytest.raises(duckdb.Error):
        con.execute(statement.format(dir=outside))
    assert not list(outside.iterdir())
    assert con.execute("SELECT count(*) FROM experiences").fetchone() == (3,)
