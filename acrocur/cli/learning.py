"""The commands that learn: ``learn`` runs the whole curriculum into a run folder; ``achieve``,
``explore`` and ``generalize`` run one phase of one skill, for those who drive it by hand."""

from __future__ import annotations

from pathlib import Path

import click

from acrocur import learning
from acrocur import mjcf as model_mod
from acrocur import report as report_mod
from acrocur import robust as robust_mod
from acrocur.cli.root import CONTEXT, Finite, cli, run_argument, stopped
from acrocur.documents import INT64_MAX
from acrocur.progress import Progress
from acrocur.run_folder import TIMESTEP_RANGE
from acrocur.stop_signals import Interrupted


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
        stopped(e, f"resume with: acrocur learn {run}")
    click.echo(
        f"{result.trials} trials in {result.wall_s:.1f} s "
        f"({result.trials_per_s:.1f} trials/s) into {run}"
    )
    click.echo(report_mod.format_table(report_mod.build(run)))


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
            stopped(e, "the phase ran that far")
        click.echo(result)

    command.help = (
        f"Run the {phase} phase of one skill on RUN, for those who drive the curriculum by hand."
        f"\n\n\b\nExample:\n  acrocur {phase} runs/c1 --skill hop --trials 300"
    )
    return command


for _phase in ("achieve", "explore", "generalize"):
    cli.add_command(_phase_command(_phase))
