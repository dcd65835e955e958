"""The ``--strobe`` and ``--video`` options of the commands that simulate a motion (query,
perform, traverse, replay): the options, the check of their paths, the drawing."""

from __future__ import annotations

from pathlib import Path

import click


def picture_options(f):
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


def check_picture_paths(*paths: Path | None) -> None:
    """Refuse an output file that cannot be written before anything is simulated."""
    for path, suffix in zip(paths, (".png", ".mp4"), strict=True):
        if path is None:
            continue
        if path.suffix.lower() != suffix:
            raise click.ClickException(f"{path}: the file name must end in {suffix}")
        if not path.parent.is_dir():
            raise click.ClickException(f"{path}: folder {path.parent} does not exist")


def pictures(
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
