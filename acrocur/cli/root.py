"""The root of the ``acrocur`` command line: the ``cli`` group, the errors it turns into exit
codes, and the options and arguments its commands share. Commands are thin: parse, call the
library, name what is wrong.

Exit codes: 0 done, 1 an error (one line naming the bad thing), 2 a usage error.
"""

from __future__ import annotations

import errno
import math
import sys
from pathlib import Path

import click
import duckdb

from acrocur import experience_log
from acrocur.action import ActionError
from acrocur.atomic_file import WriteError
from acrocur.curriculum_plan import CurriculumError
from acrocur.log_files import LogFileError
from acrocur.morphology import MorphologyError
from acrocur.run_folder import RunError
from acrocur.runner import RunnerError
from acrocur.skill_model import ModelError
from acrocur.skills import UnknownSkill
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


def stopped(e: Interrupted, then: str) -> None:
    """Say how far a run stopped by a signal got, and exit with the shell's code for it."""
    click.echo(
        f"stopped by {e.signal_name}: {e.trials} trials are in the log, each whole; {then}",
        err=True,
    )
    sys.exit(130 if e.signal_name == "SIGINT" else 143)  # the shell's codes for them
