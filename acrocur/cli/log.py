"""The commands that read a run's experience log: ``replay`` simulates one logged trial again
and checks it, ``sql`` runs one read-only statement over the log's tables."""

from __future__ import annotations

import csv
import io
import sys

import click
import duckdb

from acrocur import experience_log, learning, user_sql
from acrocur.cli.json_output import emit_json
from acrocur.cli.pictures import check_picture_paths, picture_options, pictures
from acrocur.cli.root import CONTEXT, cli, run_argument
from acrocur.skills import TRIAL_KINDS
from acrocur.skills.base import describe


@cli.command(context_settings=CONTEXT)
@run_argument
@click.argument("trial_id", type=int)
@click.option(
    "--body",
    metavar="NAME|FILE",
    help="Replay on this body instead of the run's body file as it is now.",
)
@click.option(
    "--stored-body",
    is_flag=True,
    help="Replay on the body values stored in RUN/run.toml (not the body file).",
)
@picture_options
@click.option("--json", "as_json", is_flag=True, help="Print the stored and replayed outcome.")
def replay(run, trial_id, body, stored_body, strobe, video, as_json):
    """Simulate trial TRIAL_ID of RUN again from its row alone and check that the outcome is
    the logged one, bit for bit; exit 1 with the first difference if it is not.

    \b
    Example:
      acrocur replay runs/c1 1234
      acrocur replay runs/c1 1234 --json --strobe trial.png --video trial.mp4
    """
    from acrocur import replay as replay_mod

    check_picture_paths(strobe, video)
    r = replay_mod.replay(
        run, trial_id, body=body, stored_body=stored_body, record=bool(strobe or video)
    )
    if as_json:
        emit_json(
            {
                "trial_id": trial_id,
                "skill": r.spec.skill,
                "phase": r.spec.phase,
                "identical": r.difference is None,
                "difference": r.difference,
                "stored": replay_mod.outcome_dict(r.stored),
                "replayed": replay_mod.outcome_dict(r.replayed),
            }
        )
    if r.difference is not None:
        raise click.ClickException(f"trial {trial_id} does not replay: {r.difference}")
    o = r.replayed
    got = describe(o.achieved, TRIAL_KINDS[r.spec.skill].task_params)
    summary = "success" if o.success else f"failed: {o.failure}"
    if not as_json:
        click.echo(
            f"trial {trial_id} ({r.spec.skill}, {r.spec.phase}) replays exactly: {summary}"
            f"{', ' + got if got else ''}; {len(o.landings)} landings, {o.sim_time:.2f} s"
        )
    if r.motion is not None:
        title = f"{r.spec.skill} trial {trial_id} ({r.spec.phase}): {summary}"
        title += f", {got}" if got else ""
        pictures(r.morph, r.motion, strobe, video, title, err=as_json)


@cli.command(context_settings=CONTEXT)
@run_argument
@click.argument("query")
@click.option(
    "--format",
    "fmt",
    type=click.Choice(["table", "csv", "json"]),
    default="table",
    show_default=True,
)
def sql(run, query, fmt):
    """Run one read-only SQL statement (a SELECT, or EXPLAIN of one) over RUN's tables
    `experiences` and `landings`.

    \b
    Example:
      acrocur sql runs/c1 "SELECT phase, count(*), avg(success::int) FROM experiences GROUP BY ALL"
    """
    learning.open_run(run)
    con = None
    try:
        con = experience_log.connect(run, read_only_sql=True)
        columns, rows = user_sql.run(con, user_sql.statement(con, query))
    except user_sql.NotOneRead as e:
        raise click.UsageError(str(e)) from None
    except duckdb.Error as e:
        raise click.ClickException(str(e).splitlines()[0]) from None
    except KeyboardInterrupt:
        click.echo("stopped by SIGINT: the query was read-only, nothing changed", err=True)
        sys.exit(130)
    finally:
        if con is not None:
            con.close()
    if fmt == "json":
        twice = sorted({c for c in columns if columns.count(c) > 1})
        if twice:
            raise click.ClickException(
                f"column name(s) {', '.join(map(repr, twice))} appear more than once; a JSON "
                f"row keeps one of each: name them apart (… AS name)"
            )
        emit_json([dict(zip(columns, r, strict=True)) for r in rows])
    elif fmt == "csv":
        buf = io.StringIO()
        w = csv.writer(buf)
        w.writerow(columns)
        w.writerows(rows)
        click.echo(buf.getvalue(), nl=False)
    else:
        click.echo(_table(columns, rows))


def _table(columns, rows) -> str:
    cells = [[str(c) for c in columns]] + [[_cell(v) for v in r] for r in rows]
    widths = [max(len(row[i]) for row in cells) for i in range(len(columns))]
    lines = ["  ".join(v.ljust(w) for v, w in zip(row, widths, strict=True)) for row in cells]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def _cell(v) -> str:
    if isinstance(v, float):
        return f"{v:.6g}"
    return "NULL" if v is None else str(v)
