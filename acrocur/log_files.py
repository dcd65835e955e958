"""Which files in a run folder's tables are the run's own batches, and which are not.

A table (``RUN/experiences``, ``RUN/landings``) holds one file per batch,
``skill=NAME/batch-NNNNNN.parquet``. Anything else is reported by path, never read as trials: a
file of another name or Parquet layout, a file whose footer cannot be read (truncated), rows of
another run (``run_id``), two files of one batch number (a batch copied in from elsewhere).

Two kinds of file are a killed run's *leftovers*, harmless and removed when ``acrocur learn``
starts (it holds the run's lock, so no writer is mid-write): a hidden temporary file
(``.NAME.tmp-PID``, written aside before its rename), and a landings file whose batch has no
experiences file (the experiences file is the batch's commit point, written last).
"""

from __future__ import annotations

import re
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

BATCH_FILE = re.compile(r"batch-(\d{6})\.parquet$")
TEMPORARY = re.compile(r"^\..+\.tmp-\d+$")
RUN_ID_COLUMN = "run_id"
SHOWN = 5  # bad files named in one error message; the rest are counted


class LogFileError(ValueError):
    """Files in a run's tables that are not its batches; the message names them."""


def batch_number(path: Path) -> int:
    return int(BATCH_FILE.search(path.name).group(1))


def batch_files(run_dir: Path, table: str) -> list[Path]:
    """The committed batch files of a table, in batch order."""
    files = [p for p in (Path(run_dir) / table).glob("skill=*/batch-*.parquet") if _is_batch(p)]
    return sorted(files, key=batch_number)


def _is_batch(path: Path) -> bool:
    return (
        path.is_file()
        and BATCH_FILE.fullmatch(path.name) is not None
        and path.parent.name.startswith("skill=")
        and len(path.parent.name) > len("skill=")
    )


def problems(run_dir: Path, schemas: dict[str, pa.Schema], run_id: str | None) -> list[str]:
    """One line per file in the tables that is not a batch of this run (``run_id``: None
    skips the check of the rows' run)."""
    found = []
    for table, schema in schemas.items():
        root = Path(run_dir) / table
        if not root.is_dir():
            continue
        seen: dict[int, Path] = {}
        for path in sorted(p for p in root.rglob("*") if not p.is_dir()):
            if TEMPORARY.match(path.name):
                continue
            why = _problem(path, schema, run_id)
            if why is None:
                n = batch_number(path)
                if n in seen:
                    why = f"batch {n} is also in {seen[n]}: a copy from elsewhere?"
                else:
                    seen[n] = path
            if why:
                found.append(f"{path}: {why}")
    return found


def _problem(path: Path, schema: pa.Schema, run_id: str | None) -> str | None:
    if not _is_batch(path):
        return "not a batch file of this run (skill=NAME/batch-NNNNNN.parquet)"
    try:
        meta = pq.read_metadata(path)
        columns = meta.schema.to_arrow_schema()
    except (OSError, pa.ArrowException) as e:
        return f"not a readable Parquet file (truncated?): {str(e).splitlines()[0]}"
    expected = {f.name: f.type for f in schema}
    got = {f.name: f.type for f in columns}
    if got != expected:
        missing = sorted(set(expected) - set(got))
        other = sorted(set(got) - set(expected))
        retyped = sorted(n for n in set(got) & set(expected) if got[n] != expected[n])
        parts = [
            f"{label} {', '.join(names)}"
            for label, names in (
                ("lacks", missing),
                ("has other columns", other),
                ("has other types for", retyped),
            )
            if names
        ]
        return f"a Parquet file of another layout ({'; '.join(parts)})"
    if run_id is not None and RUN_ID_COLUMN in expected:
        ids = _values_of(path, meta, RUN_ID_COLUMN)
        if ids - {run_id}:
            return f"rows of another run ({', '.join(sorted(map(str, ids - {run_id})))})"
    return None


def _values_of(path: Path, meta: pq.FileMetaData, column: str) -> set:
    """The distinct values of a column: from the footer's statistics where they pin it to one
    value, else read."""
    index = meta.schema.to_arrow_schema().get_field_index(column)
    values = set()
    for g in range(meta.num_row_groups):
        stats = meta.row_group(g).column(index).statistics
        if stats is None or not stats.has_min_max or stats.min != stats.max:
            return set(pq.read_table(path, columns=[column]).column(column).to_pylist())
        values.add(stats.min)
    return values


def check(run_dir: Path, schemas: dict[str, pa.Schema], run_id: str | None) -> None:
    """Raise :class:`LogFileError` naming the files that are not this run's batches."""
    found = problems(run_dir, schemas, run_id)
    if not found:
        return
    shown = "\n  ".join(found[:SHOWN])
    more = f"\n  … and {len(found) - SHOWN} more" if len(found) > SHOWN else ""
    raise LogFileError(
        f"{run_dir} has {len(found)} file(s) in its tables that are not its batches:\n"
        f"  {shown}{more}\n"
        f"Move them out of {run_dir} (nothing reads them as trials until then); a batch that "
        f"was lost is simulated again when acrocur learn resumes the run."
    )


def leftovers(run_dir: Path, tables: tuple[str, str]) -> list[Path]:
    """A killed run's leftovers (see the module's text); ``tables``: (experiences, landings)."""
    run_dir = Path(run_dir)
    out = sorted(p for p in run_dir.rglob(".*.tmp-*") if TEMPORARY.match(p.name))
    experiences, landings = tables
    committed = {(p.parent.name, p.name) for p in batch_files(run_dir, experiences)}
    out += [p for p in batch_files(run_dir, landings) if (p.parent.name, p.name) not in committed]
    return out


def remove_leftovers(run_dir: Path, tables: tuple[str, str]) -> int:
    """Remove a killed run's leftovers; only while holding the run's lock. Returns how many."""
    found = leftovers(run_dir, tables)
    for path in found:
        path.unlink(missing_ok=True)
    return len(found)
