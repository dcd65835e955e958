"""The experience log: every trial as one Parquet row, the single source of truth of a run.

Layout (hive-partitioned by skill, append-only, one file per batch)::

    RUN/experiences/skill=hop/batch-000003.parquet    one row per trial
    RUN/landings/skill=hop/batch-000003.parquet       one row per landing of those trials

Each file is written aside and renamed, so a reader sees it whole or not at all; a batch's
experiences file is written last, its commit point. Any Parquet reader reads the folders as they
are; the run's own code first has :mod:`acrocur.log_files` check that every file there is one of
the run's batches, so a foreign or truncated file is named, never read as trials.
"""

from __future__ import annotations

import dataclasses
import datetime as dt
import functools
import hashlib
import json
import re
import tomllib
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import duckdb
import pyarrow as pa
import pyarrow.parquet as pq

from acrocur import documents, log_files, run_folder
from acrocur.action import Action
from acrocur.atomic_file import write_atomic, write_text
from acrocur.physics import FigureState
from acrocur.run_folder import RUN_TOML
from acrocur.run_lock import RunLock
from acrocur.trial import LandingRecord, TrialOutcome, TrialSpec

EXPERIENCES, LANDINGS = "experiences", "landings"
# The skill names of trials the curriculum does not make, which a resume does not replay and a
# report counts apart: traversals (traverse.traversal) and performs (perform.py).
TRAVERSE, PERFORM = "traverse", "perform"
UNLEARNED = (TRAVERSE, PERFORM)
LEARNED_SQL = "skill NOT IN (" + ", ".join(f"'{s}'" for s in UNLEARNED) + ")"  # SQL: their rows
CONTEXTS = "contexts"  # RUN/contexts/DIGEST.json: the frozen models trials called on
TASK_COLUMNS = ("speed", "length", "height")  # flat columns for the task parameters

PIECE = pa.struct([("duration", pa.float64()), ("theta", pa.float64()), ("kp", pa.float64())])
EXPERIENCE_SCHEMA = pa.schema(
    [
        ("trial_id", pa.int64()),
        ("run_id", pa.string()),
        ("batch", pa.int32()),
        ("created_at", pa.timestamp("us", tz="UTC")),
        ("phase", pa.string()),
        ("morphology", pa.string()),
        ("morphology_digest", pa.string()),
        ("seed", pa.int64()),
        ("timestep", pa.float64()),
        ("init_speed", pa.float64()),
        ("action", pa.list_(PIECE)),
        *[(f"req_{c}", pa.float64()) for c in TASK_COLUMNS],
        *[(c, pa.float64()) for c in TASK_COLUMNS],
        ("measures", pa.map_(pa.string(), pa.float64())),
        ("success", pa.bool_()),
        ("failure", pa.string()),
        ("landings", pa.int32()),
        ("sim_time", pa.float64()),
        ("steps", pa.int64()),
        ("wall_s", pa.float64()),
        ("context", pa.string()),  # digest of the models the trial called on; null: none
        ("chain", pa.string()),  # an acrobatics trial's chain (JSON); null for other skills
    ]
)
LANDING_SCHEMA = pa.schema(
    [
        ("trial_id", pa.int64()),
        ("landing", pa.int32()),
        ("time", pa.float64()),
        ("com_x", pa.float64()),
        ("com_z", pa.float64()),
        ("com_vx", pa.float64()),
        ("com_vz", pa.float64()),
        ("pitch", pa.float64()),
        ("hip", pa.float64()),
        ("foot_x", pa.float64()),
        ("takeoff_time", pa.float64()),
        ("takeoff_foot_x", pa.float64()),
        ("peak_height", pa.float64()),
        ("qpos", pa.list_(pa.float64())),
        ("qvel", pa.list_(pa.float64())),
    ]
)


class ExperienceLog:
    """Appends batches to a run folder and opens SQL views over them."""

    def __init__(
        self,
        run_dir: Path,
        *,
        run_id: str,
        morphology: str,
        digest: str,
        seed: int,
        timestep: float,
    ):
        self.run_dir = Path(run_dir)
        self.run_id, self.morphology, self.digest = run_id, morphology, digest
        self.seed, self.timestep = seed, timestep

    def append(
        self, batch: int, skill: str, specs: Sequence[TrialSpec], outcomes: Sequence[TrialOutcome]
    ) -> None:
        """Write one batch: the models its trials called on, its landings, then (the commit
        point) its trials."""
        for spec in specs:
            if spec.context:
                write_context(self.run_dir, spec.context)
        name = f"batch-{batch:06d}.parquet"
        now = dt.datetime.now(dt.UTC)
        _write_atomic(self.run_dir / LANDINGS / f"skill={skill}" / name, landing_table(outcomes))
        _write_atomic(
            self.run_dir / EXPERIENCES / f"skill={skill}" / name,
            self.experience_table(batch, specs, outcomes, now),
        )

    def experience_table(self, batch, specs, outcomes, now) -> pa.Table:
        rows = []
        for spec, out in zip(specs, outcomes, strict=True):
            if spec.trial_id != out.trial_id:
                raise ValueError(f"outcome {out.trial_id} does not answer spec {spec.trial_id}")
            rows.append(
                {
                    "trial_id": spec.trial_id,
                    "run_id": self.run_id,
                    "batch": batch,
                    "created_at": now,
                    "phase": spec.phase,
                    "morphology": self.morphology,
                    "morphology_digest": self.digest,
                    "seed": self.seed,
                    "timestep": self.timestep,
                    "init_speed": spec.init.get("speed"),
                    "action": spec.action.to_list(),
                    **{f"req_{c}": spec.request.get(c) for c in TASK_COLUMNS},
                    **{c: out.achieved.get(c) for c in TASK_COLUMNS},
                    "measures": list(out.achieved.items()),
                    "success": out.success,
                    "failure": out.failure,
                    "landings": len(out.landings),
                    "sim_time": out.sim_time,
                    "steps": out.steps,
                    "wall_s": out.wall_s,
                    "context": context_digest(spec.context),
                    "chain": spec.chain or None,
                }
            )
        return pa.Table.from_pylist(rows, schema=EXPERIENCE_SCHEMA)


def append_apart(
    run_dir: Path,
    skill: str,
    spec: TrialSpec,
    outcome: TrialOutcome,
    *,
    first_id: int,
    first_batch: int,
    seed: int,
) -> int:
    """Append one trial the curriculum did not make (of a skill of ``UNLEARNED``) in a batch of
    its own, while no one else writes the run; returns its trial id. The n-th such trial of
    ``skill`` (from 0) is trial ``first_id + n`` in batch ``first_batch + n``: numbers above any
    curriculum's, so a run learned further never meets them."""
    doc = run_folder.read(run_dir)
    morph = run_folder.stored_morphology(doc)
    log = ExperienceLog(
        run_dir,
        run_id=doc["run_id"],
        morphology=morph.name,
        digest=morph.digest,
        seed=seed,
        timestep=doc["timestep"],
    )
    with RunLock(run_dir):
        n = sum(p.parent.name == f"skill={skill}" for p in batch_files(run_dir))
        trial_id = first_id + n
        spec = dataclasses.replace(spec, trial_id=trial_id, batch=first_batch + n)
        outcome = dataclasses.replace(outcome, trial_id=trial_id)
        log.append(first_batch + n, skill, [spec], [outcome])
    return trial_id


def landing_table(outcomes: Sequence[TrialOutcome]) -> pa.Table:
    rows = []
    for out in outcomes:
        for L in out.landings:
            s = L.state
            rows.append(
                {
                    "trial_id": out.trial_id,
                    "landing": L.index,
                    "time": s.time,
                    "com_x": s.com_x,
                    "com_z": s.com_z,
                    "com_vx": s.com_vx,
                    "com_vz": s.com_vz,
                    "pitch": s.pitch,
                    "hip": s.hip,
                    "foot_x": s.foot_x,
                    "takeoff_time": L.takeoff_time,
                    "takeoff_foot_x": L.takeoff_foot_x,
                    "peak_height": L.peak_height,
                    "qpos": list(s.qpos),
                    "qvel": list(s.qvel),
                }
            )
    return pa.Table.from_pylist(rows, schema=LANDING_SCHEMA)


# A batch's trials share a context of models as JSON text, hundreds of kB: hashed once, not for
# each row and each file check, so the main process does not keep the workers waiting.
@functools.lru_cache(maxsize=16)
def context_digest(context: tuple[tuple[str, str], ...]) -> str | None:
    """A short digest of a trial's context, None for none."""
    if not context:
        return None
    return hashlib.sha256(json.dumps(list(context)).encode()).hexdigest()[:16]


def write_context(run_dir: Path, context: tuple[tuple[str, str], ...]) -> None:
    """Keep a context as RUN/contexts/DIGEST.json, once (written aside, then renamed)."""
    path = Path(run_dir) / CONTEXTS / f"{context_digest(context)}.json"
    if path.exists():  # the batch's other trials, or an earlier batch, wrote it
        return
    write_text(path, json.dumps({name: json.loads(text) for name, text in context}, indent=1))


def read_context(run_dir: Path, digest: str | None) -> tuple[tuple[str, str], ...]:
    """The context a row's digest names, as its trials carried it."""
    if digest is None:
        return ()
    path = Path(run_dir) / CONTEXTS / f"{digest}.json"
    doc = documents.read_json(path, log_files.LogFileError, "context file (models trials used)")
    context = tuple((name, model_text(model)) for name, model in doc.items())
    if context_digest(context) != digest:
        raise log_files.LogFileError(f"{path}: does not hold the models its name says (edited?)")
    return context


def model_text(model: dict[str, Any]) -> str:
    """A model as the one JSON text a trial's context carries (sorted keys, so it is stable)."""
    return json.dumps(model, sort_keys=True)


def _write_atomic(path: Path, table: pa.Table) -> None:
    write_atomic(path, lambda tmp: pq.write_table(table, tmp, compression="zstd"))


def batch_files(run_dir: Path, table: str = EXPERIENCES) -> list[Path]:
    """The committed batch files of a table, in batch order."""
    return log_files.batch_files(run_dir, table)


SCHEMAS = {EXPERIENCES: EXPERIENCE_SCHEMA, LANDINGS: LANDING_SCHEMA}


def check_files(run_dir: Path) -> None:
    """Raise :class:`~acrocur.log_files.LogFileError` if a file in the run's tables is not one
    of its batches (foreign, truncated, another run's)."""
    log_files.check(run_dir, SCHEMAS, _run_id(run_dir))


def remove_leftovers(run_dir: Path) -> int:
    """Remove what a killed run left half-done; only while holding the run's lock."""
    return log_files.remove_leftovers(run_dir, (EXPERIENCES, LANDINGS))


def _run_id(run_dir: Path) -> str | None:
    path = Path(run_dir) / RUN_TOML
    try:
        return tomllib.loads(path.read_text()).get("run_id")
    except (OSError, ValueError):  # unreadable, not UTF-8, not TOML: read() names it
        return None


def connect(run_dir: Path, *, read_only_sql: bool = False) -> duckdb.DuckDBPyConnection:
    """An in-memory DuckDB with ``experiences`` and ``landings`` over the run.

    The files are checked first (:func:`check_files`): a file that is not one of the run's
    batches stops every reader with its path.

    For the run's own code they are views over the files. With ``read_only_sql`` (user SQL)
    they are tables copied in memory, and then the connection is locked down: no file access
    at all, no extensions, no configuration changes, so a statement can read the run's rows and
    nothing else, and write nowhere."""
    check_files(run_dir)
    con = duckdb.connect(":memory:")
    con.execute("SET enable_progress_bar_print = false")  # it would print amid the rows
    kind = "TABLE" if read_only_sql else "VIEW"
    for table, schema in ((EXPERIENCES, EXPERIENCE_SCHEMA), (LANDINGS, LANDING_SCHEMA)):
        files = batch_files(run_dir, table)
        if files:
            try:
                con.execute(f"CREATE {kind} {table} AS {_select_files(files)}")
            except duckdb.Error as e:
                raise damaged(run_dir) or e from None
        else:
            empty = schema.append(pa.field("skill", pa.string())).empty_table()
            con.register(f"_{table}_empty", empty)
            con.execute(f"CREATE {kind} {table} AS SELECT * FROM _{table}_empty")
            con.unregister(f"_{table}_empty")
    if read_only_sql:
        # DuckDB leaves its temporary directory (./.tmp) open to file functions even with
        # external access off; with none, a statement can reach no file at all.
        con.execute("SET temp_directory = ''")
        con.execute("SET enable_external_access = false")
        con.execute("SET autoinstall_known_extensions = false")
        con.execute("SET autoload_known_extensions = false")
        con.execute("SET lock_configuration = true")
    return con


def _select_files(files: list[Path]) -> str:
    """A SELECT over exactly these batch files, their skill (the folder ``skill=NAME``) as the
    last column. Each path is escaped for DuckDB's globbing, which would read a run folder
    named ``runs/br[1]`` as ``runs/br1``; and no hive partitioning, which would take a run
    folder's own ``key=value`` name for a column."""
    by_skill: dict[str, list[Path]] = {}
    for path in files:
        by_skill.setdefault(path.parent.name.split("=", 1)[1], []).append(path)
    parts = [
        f"SELECT *, {_quote(skill)} AS skill FROM read_parquet("
        f"[{', '.join(_quote(_glob_escaped(p)) for p in paths)}])"
        for skill, paths in by_skill.items()
    ]
    return " UNION ALL ".join(parts)


def _glob_escaped(path: Path) -> str:
    """``path`` as a DuckDB glob that matches it alone: its wildcards in brackets."""
    return re.sub(r"([\[*?])", r"[\1]", str(Path(path).resolve()))


def damaged(run_dir: Path) -> log_files.LogFileError | None:
    """The error naming the first batch file whose data cannot be read (its footer read,
    :func:`check_files` passed it), or None: for a failure deep in a query over the run."""
    for table, schema in SCHEMAS.items():
        for path in batch_files(run_dir, table):
            try:
                _read_rows(path, schema)
            except log_files.LogFileError as e:
                return e
    return None


def _quote(s: str) -> str:
    return "'" + s.replace("'", "''") + "'"


def landing_state(r: dict[str, Any]) -> FigureState:
    """The figure's state at a landing, from its row of the landings table."""
    return FigureState(
        time=r["time"],
        qpos=tuple(r["qpos"]),
        qvel=tuple(r["qvel"]),
        com_x=r["com_x"],
        com_z=r["com_z"],
        com_vx=r["com_vx"],
        com_vz=r["com_vz"],
        foot_x=r["foot_x"],
        pitch=r["pitch"],
        hip=r["hip"],
    )


def _landing_from_row(r: dict[str, Any]) -> LandingRecord:
    state = landing_state(r)
    return LandingRecord(
        r["landing"], state, r["takeoff_time"], r["takeoff_foot_x"], r["peak_height"]
    )


def _trial_from_row(
    r: dict[str, Any],
    skill: str,
    landings: list[LandingRecord],
    context: tuple[tuple[str, str], ...] = (),
) -> tuple[TrialSpec, TrialOutcome]:
    spec = TrialSpec(
        trial_id=r["trial_id"],
        skill=skill,
        phase=r["phase"],
        action=Action.from_list(r["action"]),
        batch=r["batch"],
        init={} if r["init_speed"] is None else {"speed": r["init_speed"]},
        request={c: r[f"req_{c}"] for c in TASK_COLUMNS if r[f"req_{c}"] is not None},
        context=context,
        chain=r.get("chain") or "",
    )
    out = TrialOutcome(
        trial_id=r["trial_id"],
        success=r["success"],
        failure=r["failure"],
        achieved=dict(r["measures"]),
        landings=tuple(sorted(landings, key=lambda L: L.index)),
        sim_time=r["sim_time"],
        steps=r["steps"],
        wall_s=r["wall_s"],
    )
    return spec, out


def read_trial(run_dir: Path, trial_id: int) -> tuple[TrialSpec, TrialOutcome, dict[str, Any]]:
    """One logged trial: its spec, its outcome and its row (body digest, seed, time step)."""
    con = connect(run_dir)
    try:
        rows = as_dicts(con.execute("SELECT * FROM experiences WHERE trial_id = ?", [trial_id]))
        landing_rows = as_dicts(
            con.execute("SELECT * FROM landings WHERE trial_id = ?", [trial_id])
        )
    finally:
        con.close()
    if not rows:
        raise KeyError(trial_id)
    row = rows[0]
    context = read_context(run_dir, row.get("context"))
    landings = [_landing_from_row(r) for r in landing_rows]
    spec, out = _trial_from_row(row, row["skill"], landings, context)
    return spec, out, row


def fetch(run_dir: Path, sql: str) -> list[tuple]:
    """The rows of one read-only query over a run's tables."""
    con = connect(run_dir)
    try:
        return con.execute(sql).fetchall()
    finally:
        con.close()


def as_dicts(result: duckdb.DuckDBPyConnection) -> list[dict[str, Any]]:
    """A query result's rows as dicts by column name."""
    columns = [d[0] for d in result.description]
    return [dict(zip(columns, r, strict=True)) for r in result.fetchall()]


def read_batches(
    run_dir: Path, *, with_landings: bool = True
) -> dict[int, tuple[list[TrialSpec], list[TrialOutcome]]]:
    """Every committed batch as the specs and outcomes it was written from, by batch number.

    Used to resume: the curriculum replays these through its phases instead of simulating.
    Without ``with_landings`` the outcomes carry only how many landings they had
    (``landing_count``), all a phase reads of them: a resume of a 20,000-trial run then holds
    its experiences, not its half a million landing states."""
    check_files(run_dir)
    landings: dict[int, list[LandingRecord]] = {}
    for path in batch_files(run_dir, LANDINGS) if with_landings else ():
        for r in _read_rows(path, LANDING_SCHEMA):
            landings.setdefault(r["trial_id"], []).append(_landing_from_row(r))
    batches: dict[int, tuple[list[TrialSpec], list[TrialOutcome]]] = {}
    contexts: dict[str | None, tuple[tuple[str, str], ...]] = {None: ()}
    for path in batch_files(run_dir, EXPERIENCES):
        skill = path.parent.name.split("=", 1)[1]
        if skill in UNLEARNED:
            continue  # traversals and performs: no phase of the curriculum made them
        for r in _read_rows(path, EXPERIENCE_SCHEMA):
            digest = r["context"]
            if digest not in contexts:
                contexts[digest] = read_context(run_dir, digest)
            spec, out = _trial_from_row(r, skill, landings.get(r["trial_id"], []), contexts[digest])
            if not with_landings:
                out = dataclasses.replace(out, landing_count=r["landings"])
            specs, outs = batches.setdefault(r["batch"], ([], []))
            specs.append(spec)
            outs.append(out)
    return batches


def _read_rows(path: Path, schema: pa.Schema) -> list[dict[str, Any]]:
    """A batch file's rows; a file whose footer reads but whose data does not (damaged inside)
    is named, like the files :func:`check_files` finds."""
    try:
        return pq.read_table(path, schema=schema).to_pylist()
    except (OSError, pa.ArrowException) as e:
        raise log_files.LogFileError(
            f"{path}: damaged Parquet file ({str(e).splitlines()[0]}); move it out of the run "
            f"folder and resume: its batch is simulated again"
        ) from None
