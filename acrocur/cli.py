"""The ``acrocur`` command line. Commands are thin: parse, call the library, name what is wrong.

Exit codes: 0 done, 1 an error (one line naming the bad thing), 2 a usage error.
"""

from __future__ import annotations

import csv
import datetime as dt
import decimal
import errno
import io
import json
import math
import sys
import uuid
from pathlib import Path

import click
import duckdb

from acrocur import experience_log, learning, user_sql
from acrocur import model as model_mod
from acrocur import morphology as morphology_mod
from acrocur import report as report_mod
from acrocur import robust as robust_mod
from acrocur import terrain as terrain_mod
from acrocur.action import ActionError
from acrocur.atomic_file import WriteError
from acrocur.curriculum import CurriculumError
from acrocur.documents import INT64_MAX
from acrocur.log_files import LogFileError
from acrocur.morphology import MorphologyError
from acrocur.progress import Progress
from acrocur.run_folder import TIMESTEP_RANGE, RunError
from acrocur.runner import RunnerError
from acrocur.skill_model import ModelError
from acrocur.skills import TRIAL_KINDS, UnknownSkill
from acrocur.skills.base import describe
from acrocur.stop_signals import Interrupted

CONTEXT = {"help_option_names": ["-h", "--help"], "max_content_width": 100}
# Library errors a user can fix; each becomes "Error: <message>" and exit code 1.
USER_ERRORS = (
    MorphologyError,
    RunError,
    CurriculumError,
    ModelError,
    UnknownSkill,
    ActionError,
    RunnerError,
    LogFileError,
)


class Group(click.Group):
    def invoke(self, ctx):
        try:
            return super().invoke(ctx)
        except USER_ERRORS as e:
            raise click.ClickException(str(e)) from None
        except duckdb.Error as e:
            # A query of the run's own failed deep in a file whose footer read (its data
            # pages damaged): name the file; anything else, DuckDB's first line.
            run = ctx.meta.get("acrocur.run")
            found = experience_log.damaged(run) if run is not None else None
            raise click.ClickException(str(found or str(e).splitlines()[0])) from None
        except WriteError as e:
            raise click.ClickException(
                f"{e}\nEvery trial written before it is whole. {_fix_for(e.errno)}, then run "
                f"the same command again: acrocur learn resumes the run."
            ) from None


def _fix_for(code: int | None) -> str:
    if code in (errno.ENOSPC, errno.EDQUOT, errno.EFBIG):
        return "Free space (or move RUN to a disk with room)"
    if code in (errno.EACCES, errno.EPERM, errno.EROFS):
        return "Make the folder writable"
    return "Name a folder that can be written"


def _emit_json(doc) -> None:
    click.echo(json.dumps(_finite(doc), indent=1, allow_nan=False, default=_jsonable))


def _finite(x):
    """JSON has no NaN: a measure that is NaN (R(s) of a recovery that fell before it caught a
    gait) is written as null, in replays, SQL rows and every other document."""
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, dict):
        return {k: _finite(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_finite(v) for v in x]
    return x


def _jsonable(x):
    """What SQL results hold beside JSON's own types: times as ISO 8601 text, intervals in
    seconds, decimals as numbers, UUIDs as text, blobs as hex."""
    if hasattr(x, "item"):
        return x.item()
    if isinstance(x, dt.datetime | dt.date | dt.time):
        return x.isoformat()
    if isinstance(x, dt.timedelta):
        return x.total_seconds()
    if isinstance(x, decimal.Decimal):
        return float(x) if x.is_finite() else None
    if isinstance(x, uuid.UUID):
        return str(x)
    if isinstance(x, bytes | bytearray | memoryview):
        return bytes(x).hex()
    raise TypeError(f"not JSON serialisable: {type(x).__name__}")


@click.group(cls=Group, context_settings=CONTEXT)
@click.version_option(package_name="acrocur")
def cli():
    """acrocur: a planar acrobot learns hops, flips, hop-flips, hop-rolls and acrobatics
    through a two-level curriculum, keeping every trial in Parquet.

    \b
    Example:
      acrocur learn runs/c1 --morphology C1 --seed 1     # all skills, 20,000 trials
      acrocur report runs/c1
      acrocur query runs/c1 hop --speed 1.2 --simulate
      acrocur sql runs/c1 "SELECT phase, count(*) FROM experiences GROUP BY ALL"
    """


class Finite(click.FloatRange):
    """A float option that is a finite number (click's FloatRange lets nan through)."""

    name = "finite float"

    def convert(self, value, param, ctx):
        x = super().convert(value, param, ctx)
        if not math.isfinite(x):
            self.fail(f"{value!r} is not a finite number", param, ctx)
        return x


FINITE = Finite()


def _note_run(ctx, param, value):
    ctx.meta["acrocur.run"] = value  # shared with the group: it names a damaged batch
    return value


run_argument = click.argument(
    "run", type=click.Path(file_okay=False, path_type=Path), callback=_note_run
)


def _skills_option(value: str | None) -> list[str] | None:
    if value is None:
        return None
    names = [s.strip() for s in value.split(",") if s.strip()]
    if not names:
        raise click.BadParameter("give at least one skill name", param_hint="--skills")
    return names


@cli.command(context_settings=CONTEXT)
@run_argument
@click.option(
    "--morphology", "-m", help="Body name (C1…C5) or path to a body TOML file. [default: C1]"
)
@click.option(
    "--trials",
    "-n",
    type=int,
    help=f"Total trial budget; on an existing RUN, a larger one raises it. "
    f"[default: {learning.DEFAULT_TRIALS}]",
)
@click.option(
    "--skills", help="Comma-separated skills to learn, in curriculum order. [default: all]"
)
@click.option(
    "--workers", "-w", type=click.IntRange(min=1), help="Worker processes. [default: all cores]"
)
@click.option(
    "--seed",
    type=click.IntRange(0, INT64_MAX),
    help=f"Seed fixing the run. [default: {learning.DEFAULT_SEED}]",
)
@click.option(
    "--timestep",
    type=Finite(*TIMESTEP_RANGE),
    help=f"Physics time step, s. [default: {model_mod.DEFAULT_TIMESTEP}]",
)
@click.option(
    "--backend",
    type=click.Choice(["local", "ray"]),
    default="local",
    show_default=True,
    help="Where trials run: processes on this machine, or a Ray cluster.",
)
@click.option("--address", help="Ray cluster address (HOST:PORT or auto); none: a local Ray.")
@click.option(
    "--curriculum",
    type=click.Path(dir_okay=False, exists=True, path_type=Path),
    help="A curriculum TOML file (order, dependencies, budget shares).",
)
@click.option(
    "--robust-requests",
    type=click.IntRange(min=0),
    default=robust_mod.REQUESTS,
    show_default=True,
    help="Random requests from real starts each learned skill's robust reliability is "
    "measured over; 0: not measured.",
)
def learn(
    run,
    morphology,
    trials,
    skills,
    workers,
    seed,
    timestep,
    backend,
    address,
    curriculum,
    robust_requests,
):
    """Run the curriculum into RUN: start it, or resume it where it stopped.

    Ctrl-C (or SIGTERM) stops after the batch in flight; a killed run loses only that batch.
    Either way the same command resumes it. --trials on an existing RUN raises its budget: the
    extra trials are a new round that goes on from every success so far.

    \b
    Example:
      acrocur learn runs/c1 --morphology C1 --seed 1
      acrocur learn runs/c1 --trials 30000     # resume, with 10,000 more trials
      acrocur learn runs/c1 --morphology C1 --skills hop --trials 2000 --seed 1
      acrocur learn runs/big --trials 300000 --backend ray --address HEAD:6379
    """
    config, entries = learning.plan_run(
        run,
        morphology=morphology,
        trials=trials,
        skills=_skills_option(skills),
        seed=seed,
        timestep=timestep,
        curriculum=curriculum,
    )
    if address and backend != "ray":
        raise click.UsageError("--address goes with --backend ray")
    changed = learning.changed_versions(run)
    if changed:
        click.echo(
            f"warning: {run} was started with other versions ({changed}); its trials from here "
            f"on are not the ones an uninterrupted run gives (a trial is chaotic in the "
            f"simulator's rounding)",
            err=True,
        )
    try:
        result = learning.learn(
            run,
            config,
            entries,
            workers=workers,
            backend=backend,
            address=address,
            progress=Progress(config.trials),
            robust_requests=robust_requests,
        )
    except Interrupted as e:
        _stopped(e, f"resume with: acrocur learn {run}")
    click.echo(
        f"{result.trials} trials in {result.wall_s:.1f} s "
        f"({result.trials_per_s:.1f} trials/s) into {run}"
    )
    click.echo(report_mod.format_table(report_mod.build(run)))


def _stopped(e: Interrupted, then: str) -> None:
    click.echo(
        f"stopped by {e.signal_name}: {e.trials} trials are in the log, each whole; {then}",
        err=True,
    )
    sys.exit(130 if e.signal_name == "SIGINT" else 143)  # the shell's codes for them


def _picture_options(f):
    f = click.option(
        "--video",
        type=click.Path(dir_okay=False, path_type=Path),
        help="Render the motion to this MP4 file, at real time.",
    )(f)
    return click.option(
        "--strobe",
        type=click.Path(dir_okay=False, path_type=Path),
        help="Draw a strobe picture of the motion to this PNG file.",
    )(f)


def _check_picture_paths(*paths: Path | None) -> None:
    """Refuse an output file that cannot be written before anything is simulated."""
    for path, suffix in zip(paths, (".png", ".mp4"), strict=True):
        if path is None:
            continue
        if path.suffix.lower() != suffix:
            raise click.ClickException(f"{path}: the file name must end in {suffix}")
        if not path.parent.is_dir():
            raise click.ClickException(f"{path}: folder {path.parent} does not exist")


def _pictures(
    morph, motion, strobe: Path | None, video: Path | None, title: str, err: bool, **panels
):
    """Draw and render the motion; say where, on stderr when stdout carries JSON. ``panels``:
    a traversal's ``terrain``, and the strobe's ``windows`` and ``captions``."""
    from acrocur import render

    terrain = panels.get("terrain")
    if strobe is not None:
        drawn = render.strobe(strobe, morph, motion, title=title, **panels)
        click.echo(f"strobe picture: {drawn}", err=err)
    if video is not None:
        click.echo(f"video: {render.video(video, morph, motion, terrain=terrain)}", err=err)


def _emit_chain(answer: dict, as_json: bool) -> None:
    if as_json:
        _emit_json(answer)
        return
    click.echo(f"acrobatics chain, seed {answer['seed']}:")
    for i, link in enumerate(answer["chain"], start=1):
        asked = describe(link["request"], ("speed", "length", "height"))
        click.echo(f"  {i}. {link['skill']:<9} {asked}")
    if "outcome" in answer:
        o = answer["outcome"]
        click.echo(
            f"  outcome: {'success' if o['success'] else 'FAILED: ' + str(o['failure'])}; "
            f"{o['landed']} of {len(answer['chain'])} skills landed, {o['on_target']} on target"
        )


@cli.command(context_settings=CONTEXT)
@run_argument
@click.argument("skill")
@click.option("--speed", type=FINITE, help="Hop speed αv, m/s.")
@click.option("--length", type=FINITE, help="Length αl, m.")
@click.option("--height", type=FINITE, help="Height αh, m.")
@click.option(
    "--seed",
    type=click.IntRange(0, INT64_MAX),
    help="acrobatics: the seed of the random chain drawn.",
)
@click.option("--simulate", is_flag=True, help="Run the action from rest and report the outcome.")
@_picture_options
@click.option("--json", "as_json", is_flag=True, help="Print one JSON document.")
def query(run, skill, speed, length, height, seed, simulate, strobe, video, as_json):
    """Ask RUN's SKILL model for the action achieving the given parameters (hop: --speed;
    flip: --length; hop-flip and hop-roll: --speed --length, their height follows from their
    length (--height may be given, and is weighed, but is not verified); acrobatics: --seed
    draws a random chain of 5 skills from the learned models).

    \b
    Example:
      acrocur query runs/c1 hop --speed 1.2 --simulate --json
      acrocur query runs/c1 hop --speed 1.2 --simulate --strobe hop.png --video hop.mp4
      acrocur query runs/c1 hop-roll --speed 1.2 --length 0.9 --simulate
      acrocur query runs/c1 acrobatics --seed 5 --simulate --json
    """
    request = {
        k: v for k, v in (("speed", speed), ("length", length), ("height", height)) if v is not None
    }
    if (strobe or video) and not simulate:
        raise click.ClickException("--strobe and --video show a simulated motion: add --simulate")
    _check_picture_paths(strobe, video)
    motion: list | None = [] if (strobe or video) else None
    if skill == "acrobatics":
        answer = learning.query_chain(run, seed, simulate=simulate, motion=motion)
        _emit_chain(answer, as_json)
        if motion:
            _, morph = learning.open_run(run)
            o = answer["outcome"]
            title = f"acrobatics, seed {seed}: {'success' if o['success'] else o['failure']}"
            _pictures(morph, motion[0], strobe, video, title, err=as_json)
        return
    answer = learning.query(run, skill, request, simulate=simulate, motion=motion)
    if as_json:
        _emit_json(answer)
    else:
        rng = report_mod.range_text(answer["range"])
        asked = describe(answer["request"], answer["request"])
        click.echo(
            f"{skill}, {asked}: {'in' if answer['in_range'] else 'OUTSIDE'} the verified range "
            f"({rng})"
        )
        if answer["approach"]:
            # a hop-flip or hop-roll runs from the nearest learned approach
            approach = describe(answer["approach"], answer["approach"])
            click.echo(f"  from the learned approach nearest the request: {approach}")
        for i, p in enumerate(answer["action"]):
            click.echo(
                f"  piece {i}: duration {p['duration']:.4f} s  theta {p['theta']:+.4f} rad  "
                f"kp {p['kp']:.1f} N·m/rad"
            )
        if simulate:
            o = answer["outcome"]
            got = ", ".join(
                f"{k} {o[k]:.3f}" for k in learning.shown_params(request, answer) if k in o
            )
            click.echo(
                f"  outcome: {'success' if o['success'] else 'FAILED: ' + str(o['failure'])}"
                f"{'; ' + got if got else ''}"
            )
    if motion:
        _, morph = learning.open_run(run)
        asked = describe(request, request)
        o = answer["outcome"]
        got = describe(o, request)
        title = f"{skill} query ({asked}): {'success' if o['success'] else o['failure']}"
        title += f", achieved {got}" if got else ""
        _pictures(morph, motion[0], strobe, video, title, err=as_json)


@cli.command(context_settings=CONTEXT)
@run_argument
@click.argument("links", nargs=-1, required=True, metavar="LINK [LINK ...]")
@_picture_options
@click.option("--json", "as_json", is_flag=True, help="Print one JSON document.")
def perform(run, links, strobe, video, as_json):
    """Perform RUN's skills one after another in one simulation, from rest: each LINK is SKILL
    or SKILL:key=value,... (hop: speed, hops; hop-flip and hop-roll: speed, length, height;
    flip: length, first only; stand: time, first only). A parameter left out is the middle of
    the skill's verified range. Between links the figure recovers and hops to the next one's
    speed; each skill answers from its model. The perform is logged as a trial of skill
    'perform'.

    \b
    Example:
      acrocur perform runs/c1 hop:speed=0.8 hop-flip:speed=1.2,length=2.0 hop-roll:length=1.0
      acrocur perform runs/c1 stand:time=0.5 flip:length=2.0 hop:speed=1.0,hops=8 --json
      acrocur perform runs/c1 hop:speed=0.6 hop:speed=1.2 --strobe hops.png
    """
    from acrocur import perform as perform_mod

    _check_picture_paths(strobe, video)
    try:
        answer, motion = perform_mod.perform(run, list(links), record=bool(strobe or video))
    except perform_mod.LinkError as e:
        raise click.UsageError(str(e)) from None
    if as_json:
        _emit_json(answer)
    else:
        for i, link in enumerate(answer["links"], start=1):
            o = link["outcome"]
            asked = describe(link["request"], link["request"])
            got = describe(
                {k: v for k, v in o.items() if v is not None}, ("speed", "length", "height")
            )
            verdict = link["failure"] or ("off target" if link.get("on_target") is False else "ok")
            verdict = "on target" if link.get("on_target") else verdict
            where = "" if link.get("in_range", True) else " (outside the verified range)"
            click.echo(f"  {i}. {link['skill']:<8} {asked}{where}: {got or '-'}; {verdict}")
        verdict = "success" if answer["success"] else f"FAILED: {answer['failure']}"
        click.echo(f"  {verdict}; {answer['landings']} landings, trial {answer['trial_id']}")
    if motion is not None:
        _, morph = learning.open_run(run)
        title = (
            f"perform {' '.join(links)}: {'success' if answer['success'] else answer['failure']}"
        )
        _pictures(morph, motion, strobe, video, title, err=as_json)


@cli.command(context_settings=CONTEXT)
@run_argument
@click.option(
    "--terrain",
    "terrain_file",
    type=click.Path(dir_okay=False, path_type=Path),
    help="A terrain file (TOML: docs/terrain.md).",
)
@click.option(
    "--seed",
    type=click.IntRange(0, INT64_MAX),
    help="Draw a random terrain with this seed instead.",
)
@click.option(
    "--difficulty",
    type=click.Choice(terrain_mod.DIFFICULTIES),
    default="medium",
    show_default=True,
    help="How hard a drawn terrain is, sized to what RUN's jumps reach.",
)
@click.option(
    "--write-terrain",
    type=click.Path(dir_okay=False, path_type=Path),
    help="Also write the terrain crossed to this TOML file.",
)
@click.option(
    "--lookahead/--no-lookahead",
    default=True,
    show_default=True,
    help="Simulate each candidate jump from its take-off before firing it; without, trust "
    "the rehearsals alone.",
)
@_picture_options
@click.option("--json", "as_json", is_flag=True, help="Print one JSON document.")
def traverse(run, terrain_file, seed, difficulty, write_terrain, lookahead, strobe, video, as_json):
    """Cross a terrain of gaps and obstacles with RUN's learned skills: at each landing the
    planner looks at the ground ahead, takes the hop-flips and hop-rolls whose rehearsed
    motion lands on free ground and clears what is in between, and fires the first of them
    that its lookahead (the body simulated ahead from this landing) sees succeed, recovery
    and all; else it hops on, at another speed where that lines a jump up. The traversal is
    logged as a trial of skill 'traverse'.

    \b
    Example:
      acrocur traverse runs/c1 --seed 3 --difficulty medium --json
      acrocur traverse runs/c1 --terrain course.toml --strobe course.png --video course.mp4
      acrocur sql runs/c1 "SELECT failure, count(*) FROM experiences
        WHERE skill = 'traverse' GROUP BY 1"

    The first traversal of a run rehearses its jumps (a few minutes) and keeps them in
    RUN/traverse/.
    """
    from acrocur import traverse as traverse_mod

    if (terrain_file is None) == (seed is None):
        raise click.UsageError("give either --terrain FILE or --seed S (a random terrain)")
    _check_picture_paths(strobe, video)
    if write_terrain is not None and not write_terrain.parent.is_dir():
        raise click.ClickException(f"{write_terrain}: folder {write_terrain.parent} does not exist")
    try:
        terrain = terrain_mod.load(terrain_file) if terrain_file is not None else None
        shown: list[Progress] = []

        def rehearsing(done: int, total: int) -> None:  # a run's first traversal: minutes
            if not shown:
                shown.append(Progress(total, stream=sys.stderr))
            shown[0].total = total
            shown[0]("traverse", "rehearsal", done, 0)

        way = traverse_mod.runway(run, progress=rehearsing)
        if shown:
            shown[0].close()
        if terrain is None:
            terrain = terrain_mod.generate(seed, difficulty, way.reach())
        result = traverse_mod.run(way, terrain, record=bool(strobe or video), lookahead=lookahead)
    except terrain_mod.TerrainError as e:
        raise click.ClickException(str(e)) from None
    result.summary["trial_id"] = traverse_mod.log(run, result)
    if write_terrain is not None:
        write_terrain.write_text(terrain.to_toml())
    s = result.summary
    if as_json:
        _emit_json(s)
    else:
        click.echo(
            f"{terrain.name}: {terrain.counted()}, "
            f"finish at {terrain.length:.2f} m; cruise {s['cruise_speed']:.2f} m/s"
        )
        for i, j in enumerate(s["skills"], start=1):
            o = j["outcome"]
            length = f", {o['length']:.2f} m long" if "length" in o else ""
            click.echo(f"  {i}. {j['skill']} from {o['take_off']:.2f} m{length}")
        verdict = "crossed" if s["success"] else f"FAILED: {s['reason']}"
        click.echo(f"  {verdict}; {s['distance']:.2f} m, trial {s['trial_id']}")
    if result.motion is not None:
        title = f"{terrain.name}: {'crossed' if s['success'] else s['reason']}"
        _pictures(
            way.morph,
            result.motion,
            strobe,
            video,
            title,
            err=as_json,
            terrain=terrain,
            windows=result.windows or None,
            captions=result.captions or None,
        )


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
@_picture_options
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

    _check_picture_paths(strobe, video)
    r = replay_mod.replay(
        run, trial_id, body=body, stored_body=stored_body, record=bool(strobe or video)
    )
    if as_json:
        _emit_json(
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
        _pictures(r.morph, r.motion, strobe, video, title, err=as_json)


@cli.command(context_settings=CONTEXT)
@run_argument
@click.option("--json", "as_json", is_flag=True, help="Print one JSON document.")
@click.option(
    "--plots",
    type=click.Path(file_okay=False, path_type=Path),
    help="Also write the run's plots (coverage, success rate, trials/s) as PNG files here.",
)
def report(run, as_json, plots):
    """Per skill: trials, successes, verified range against the paper's, reliability.

    \b
    Example:
      acrocur report runs/c1 --json
      acrocur report runs/c1 --plots runs/c1/plots
    """
    doc = report_mod.build(run)
    if as_json:
        _emit_json(doc)
    else:
        click.echo(report_mod.format_table(doc))
    if plots is not None:
        from acrocur.plots import write_plots

        for path in write_plots(run, plots):
            click.echo(f"plot: {path}", err=as_json)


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
        _emit_json([dict(zip(columns, r, strict=True)) for r in rows])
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


# --- phases by hand --------------------------------------------------------------------------
def _phase_command(phase: str):
    @click.command(name=phase, context_settings=CONTEXT)
    @run_argument
    @click.option("--skill", required=True, help="The skill, e.g. hop.")
    @click.option("--trials", "-n", type=click.IntRange(min=1), help="Trials for this phase.")
    @click.option("--workers", "-w", type=click.IntRange(min=1), help="Worker processes.")
    def command(run, skill, trials, workers):
        try:
            result = learning.run_phase(
                run,
                skill,
                phase,
                trials=trials,
                workers=workers,
                progress=Progress(trials or learning.PHASE_DEFAULT_TRIALS[phase]),
            )
        except Interrupted as e:
            _stopped(e, "the phase ran that far")
        click.echo(result)

    command.help = (
        f"Run the {phase} phase of one skill on RUN, for those who drive the curriculum by hand."
        f"\n\n\b\nExample:\n  acrocur {phase} runs/c1 --skill hop --trials 300"
    )
    return command


for _phase in ("achieve", "explore", "generalize"):
    cli.add_command(_phase_command(_phase))


# --- bodies ----------------------------------------------------------------------------------
@cli.group(cls=Group, context_settings=CONTEXT)
def morphology():
    """The bodies: list them, show one, export its MJCF.

    \b
    Example:
      acrocur morphology export C3 > c3.xml
    """


@morphology.command(name="list", context_settings=CONTEXT)
def morphology_list():
    """List the known bodies.

    \b
    Example:
      acrocur morphology list
    """
    for folder in morphology_mod.search_dirs():
        for path in sorted(folder.glob("*.toml")):
            try:
                m = morphology_mod.load_file(path)
            except MorphologyError as e:
                click.echo(f"(skipped: {e})", err=True)
                continue
            click.echo(f"{m.name:<6} {m.total_mass:5.1f} kg  {m.description}")


@morphology.command(name="show", context_settings=CONTEXT)
@click.argument("name")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON document.")
def morphology_show(name, as_json):
    """Show a body's values (NAME or path to a TOML file).

    \b
    Example:
      acrocur morphology show C1
    """
    m = morphology_mod.resolve(name)
    doc = {**m.to_dict(), "digest": m.digest, "source": m.source, "total_mass": m.total_mass}
    if as_json:
        _emit_json(doc)
        return
    click.echo(f"{m.name}: {m.description}\n  source {m.source}\n  digest {m.digest}")
    for section, fields in morphology_mod.SCHEMA.items():
        values = doc.get(section)
        if values is None:
            continue
        click.echo(f"  [{section}]")
        for key, spec in fields.items():
            click.echo(f"    {key:<13} {values[key]!s:<16} {spec.unit:<10} {spec.doc}")


@morphology.command(name="export", context_settings=CONTEXT)
@click.argument("name")
@click.option(
    "--timestep",
    type=Finite(*TIMESTEP_RANGE),
    default=model_mod.DEFAULT_TIMESTEP,
    show_default=True,
    help="Physics time step, s.",
)
def morphology_export(name, timestep):
    """Print a body's MJCF (as built through mujoco.MjSpec) on stdout.

    \b
    Example:
      acrocur morphology export C1 > c1.xml
    """
    sys.stdout.write(model_mod.to_xml(morphology_mod.resolve(name), timestep=timestep))


@cli.command(context_settings=CONTEXT)
@click.option("--workers", "-w", type=click.IntRange(min=1), help="Workers. [default: all cores]")
@click.option(
    "--trials",
    "-n",
    type=click.IntRange(min=4),
    default=96,
    show_default=True,
    help="Trials per skill.",
)
@click.option("--morphology", "-m", default="C1", show_default=True, help="Body name or file.")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON document.")
def bench(workers, trials, morphology, as_json):
    """Throughput on this machine: steps/s inside real trials against raw MuJoCo stepping of
    the very same physics, serially and with all workers.

    \b
    Example:
      acrocur bench --json
    """
    from acrocur import bench as bench_mod

    doc = bench_mod.run(
        morphology_mod.resolve(morphology),
        model_mod.DEFAULT_TIMESTEP,
        workers=workers,
        trials=trials,
    )
    if as_json:
        _emit_json(doc)
        return
    click.echo(f"{doc['morphology']}, {doc['workers']} workers, {doc['trials']} trials per skill")
    for skill, s in doc["skills"].items():
        click.echo(
            f"{skill:<10} trials {s['trial_steps_per_s']:>11,.0f} steps/s "
            f"(serial {s['trial_steps_per_s_serial']:,.0f}, {s['speedup']:.2f}×)  "
            f"raw {s['raw_steps_per_s']:>11,.0f} steps/s ({s['raw_speedup']:.2f}×)  "
            f"ratio {s['ratio']:.2f}  "
            f"{s['trials_per_s']:.1f} trials/s  {s['realtime_factor']:.0f}× real time"
        )
