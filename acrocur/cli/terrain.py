"""The command that crosses a terrain: ``traverse`` plans and fires RUN's jumps over gaps and
obstacles, from a terrain file or a drawn one."""

from __future__ import annotations

import sys
from pathlib import Path

import click

from acrocur import terrain as terrain_mod
from acrocur.cli.json_output import emit_json
from acrocur.cli.pictures import check_picture_paths, picture_options, pictures
from acrocur.cli.root import CONTEXT, cli, run_argument
from acrocur.documents import INT64_MAX
from acrocur.progress import Progress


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
@picture_options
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
    check_picture_paths(strobe, video)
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
        emit_json(s)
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
        pictures(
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
