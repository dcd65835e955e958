"""The command that measures this machine: ``bench``, simulation throughput."""

from __future__ import annotations

import click

from acrocur import mjcf as model_mod
from acrocur import morphology as morphology_mod
from acrocur.cli.json_output import emit_json
from acrocur.cli.root import CONTEXT, cli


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
        emit_json(doc)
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
