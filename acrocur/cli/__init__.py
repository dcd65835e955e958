"""The ``acrocur`` command line (the entry point ``acrocur.cli:cli``).

``root`` holds the group, the errors it turns into exit codes and the options the commands
share; each command module registers its commands on that group when it is imported here:

- ``learning``: learn, and the phases by hand (achieve, explore, generalize)
- ``skills``: query, perform, report (what a run's learned skills do)
- ``terrain``: traverse (a run's skills across gaps and obstacles)
- ``log``: replay, sql (a run's experience log)
- ``bodies``: morphology list, show, export
- ``throughput``: bench (this machine's simulation speed)

``json_output`` and ``pictures`` are the ``--json`` and ``--strobe``/``--video`` output the
commands share. No command module imports this package, only ``root`` and those two.

Exit codes: 0 done, 1 an error (one line naming the bad thing), 2 a usage error.
"""

# Importing a command module registers its commands on the group.
from acrocur.cli import bodies, learning, log, skills, terrain, throughput  # noqa: F401
from acrocur.cli.root import cli

__all__ = ["cli"]
