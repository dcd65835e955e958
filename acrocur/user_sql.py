"""A user's SQL over a run (``acrocur sql``): exactly one read-only statement, run so that
Ctrl-C stops it.

The connection it runs on is ``experience_log.connect(run, read_only_sql=True)``: the tables
copied in memory, no file reachable. Here only the statement is checked and run.
"""

from __future__ import annotations

import threading
from typing import Any

import duckdb

# SELECT covers WITH, VALUES, FROM-first, DESCRIBE, SUMMARIZE and SHOW; EXPLAIN only plans one.
READS = (duckdb.StatementType.SELECT, duckdb.StatementType.EXPLAIN)


class NotOneRead(ValueError):
    """A query that is not exactly one read-only statement; the message says what it is."""


def statement(con: duckdb.DuckDBPyConnection, query: str) -> duckdb.Statement:
    """The one statement of ``query``, if it only reads."""
    statements = con.extract_statements(query)
    if len(statements) != 1:
        raise NotOneRead(f"give exactly one SQL statement, not {len(statements)}")
    kind = statements[0].type
    if kind not in READS:
        raise NotOneRead(f"acrocur sql only reads: {kind.name} is not a SELECT")
    return statements[0]


def run(con: duckdb.DuckDBPyConnection, stmt: duckdb.Statement) -> tuple[list[str], list[tuple]]:
    """The column names and rows of ``stmt``. It runs on a thread: the main thread waits where
    Python sees a Ctrl-C (DuckDB, in a long query, may never hand it back), interrupts the
    query and raises KeyboardInterrupt."""
    done: dict[str, Any] = {}
    # An Event, not Thread.join: a join that a KeyboardInterrupt breaks into can take the
    # thread for finished while it still runs (CPython 3.11), and the connection is then busy.
    finished = threading.Event()

    def work() -> None:
        try:
            result = con.execute(stmt)
            done["columns"] = [d[0] for d in result.description] if result.description else []
            done["rows"] = result.fetchall()
        except BaseException as e:  # handed to the main thread as it is
            done["error"] = e
        finally:
            finished.set()

    threading.Thread(target=work, name="acrocur-sql", daemon=True).start()
    try:
        while not finished.wait(0.1):
            pass
    except KeyboardInterrupt:
        con.interrupt()
        finished.wait(10.0)
        raise
    if "error" in done:
        raise done["error"]
    return done["columns"], done["rows"]
