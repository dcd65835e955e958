"""The commands that use a run's learned skills: ``query`` asks one skill's model for an
action, ``perform`` chains skills into one simulation, ``report`` sums up every skill."""

from __future__ import annotations

from pathlib import Path

import click

from acrocur import learning
from acrocur import report as report_mod
from acrocur.cli.json_output import emit_json
from acrocur.cli.pictures import check_picture_paths, picture_options, pictures
from acrocur.cli.root import CONTEXT, FINITE, cli, run_argument
from acrocur.documents import INT64_MAX
from acrocur.skills.base import describe


def _emit_chain(answer: dict, as_json: bool) -> None:
    if as_json:
        emit_json(answer)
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
@picture_options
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
    check_picture_paths(strobe, video)
    motion: list | None = [] if (strobe or video) else None
    if skill == "acrobatics":
        answer = learning.query_chain(run, seed, simulate=simulate, motion=motion)
        _emit_chain(answer, as_json)
        if motion:
            _, morph = learning.open_run(run)
            o = answer["outcome"]
            title = f"acrobatics, seed {seed}: {'success' if o['success'] else o['failure']}"
            pictures(morph, motion[0], strobe, video, title, err=as_json)
        return
    answer = learning.query(run, skill, request, simulate=simulate, motion=motion)
    if as_json:
        emit_json(answer)
    else:
        rng = report_mod.range_text(answer["range"])
        asked = describe(answer["request"], answer["request"])
        click.echo(
            f"{skill}, {asked}: {'in' if answer['in_range'] else 'OUTSIDE'} the verified range "
            f"({rng})"
        )
        if "performed" in answer:
            # hop: faster hops than its actions hold are held by the gaits' feedback
            held = report_mod.range_text(answer["performed"])
            v = answer["request"]["speed"]
            click.echo(f"  a perform holds hops of {held}: acrocur perform {run} hop:speed={v}")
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
        pictures(morph, motion[0], strobe, video, title, err=as_json)


@cli.command(context_settings=CONTEXT)
@run_argument
@click.argument("links", nargs=-1, required=True, metavar="LINK [LINK ...]")
@picture_options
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

    check_picture_paths(strobe, video)
    try:
        answer, motion = perform_mod.perform(run, list(links), record=bool(strobe or video))
    except perform_mod.LinkError as e:
        raise click.UsageError(str(e)) from None
    if as_json:
        emit_json(answer)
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
        pictures(morph, motion, strobe, video, title, err=as_json)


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
        emit_json(doc)
    else:
        click.echo(report_mod.format_table(doc))
    if plots is not None:
        from acrocur.plots import write_plots

        for path in write_plots(run, plots):
            click.echo(f"plot: {path}", err=as_json)
