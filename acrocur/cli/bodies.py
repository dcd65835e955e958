"""The ``morphology`` commands, on the bodies: list them, show one, export its MJCF."""

from __future__ import annotations

import sys

import click

from acrocur import mjcf as model_mod
from acrocur import morphology as morphology_mod
from acrocur.cli.json_output import emit_json
from acrocur.cli.root import CONTEXT, Finite, Group, cli
from acrocur.morphology import MorphologyError
from acrocur.run_folder import TIMESTEP_RANGE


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
        emit_json(doc)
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
