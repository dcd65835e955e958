"""A run folder and its ``run.toml``: what the run is, so it can be checked, resumed and replayed.

``run.toml`` records the body (its values in full, and their digest), the seed, the time step,
the trial budget, the skills, and the versions of what produced the rows: those the run started
with, and each session's. Opening an existing run with other settings is refused with the
difference named; other versions are allowed, and named (:func:`changed_versions`).
"""

from __future__ import annotations

import datetime as dt
import hashlib
import json
import platform
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from typing import Any

import mujoco
import tomli_w

from acrocur import cpu_kernels, documents
from acrocur import morphology as morphology_mod
from acrocur.atomic_file import write_text
from acrocur.documents import INT64_MAX, whole
from acrocur.morphology import Morphology

RUN_TOML = "run.toml"
REQUIRED = ("run_id", "seed", "timestep", "trials", "skills", "morphology")
# s. Above, MuJoCo's contacts and the PD hip lose their accuracy; below, a trial of a few
# seconds takes so many steps that a batch (what Ctrl-C waits for) runs for hours.
TIMESTEP_RANGE = (1e-4, 0.01)


class RunError(ValueError):
    """A run folder that cannot be used as asked; the message names the difference."""


@dataclass(frozen=True)
class RunConfig:
    morphology: Morphology
    seed: int
    timestep: float  # s
    trials: int  # total trial budget
    skills: tuple[str, ...]
    # the budget as it grew, cumulative: (20000,), or (20000, 30000) after a resume raised it;
    # empty: (trials,)
    rounds: tuple[int, ...] = ()
    # the curriculum's [[skill]] tables the run follows (curriculum_plan.plan_as_dicts)
    plan: tuple[dict[str, Any], ...] = ()
    # a resumed run's id as its run.toml gives it (one from before the id covered the budget,
    # the skills and the plan keeps its own); None: a new run's, from what defines its rows
    stored_id: str | None = None

    @property
    def budget_rounds(self) -> tuple[int, ...]:
        return self.rounds or (self.trials,)

    @property
    def run_id(self) -> str:
        """Fixed by what defines the run's rows, so the same command gives the same rows, and
        a batch of a run with another budget, skill list or curriculum is not taken for one."""
        if self.stored_id is not None:
            return self.stored_id
        return identity(
            self.morphology.digest,
            self.seed,
            self.timestep,
            self.budget_rounds[0],
            self.skills,
            self.plan,
        )


def identity(digest: str, seed: int, timestep: float, budget: int, skills, plan) -> str:
    """The id of a run's rows: the body's digest, the seed, the time step, the first round's
    budget (a resume that raises it extends the rows), the skills and the curriculum."""
    key = json.dumps(
        [digest, seed, repr(timestep), budget, list(skills), [dict(e) for e in plan]],
        sort_keys=True,
    )
    return hashlib.sha256(key.encode()).hexdigest()[:12]


def _legacy_identity(digest: str, seed: int, timestep: float) -> str:
    """The id of a run from before the id covered budget, skills and curriculum."""
    return hashlib.sha256(f"{digest}:{seed}:{timestep!r}".encode()).hexdigest()[:12]


# What shapes a trial's numbers: the simulator, and the numerics of the gaits' LQR and of CMA-ES,
# down to the BLAS kernels they run on (cpu_kernels.py). A trial is chaotic in them: another
# release or kernel gives another run from the same code and seed (docs/decisions.md).
SHAPING = ("mujoco", "numpy", "scipy", "cma", "openblas", "numpy_simd")


def versions() -> dict[str, str]:
    def version(dist: str) -> str:
        try:
            return metadata.version(dist)
        except metadata.PackageNotFoundError:
            return "unknown"

    return {
        "acrocur": version("acrocur"),
        "mujoco": mujoco.__version__,
        "numpy": version("numpy"),
        "scipy": version("scipy"),
        "cma": version("cma"),
        **cpu_kernels.loaded(),  # the kernels, which shape trials as versions do
        "python": platform.python_version(),
    }


def changed_versions(doc: dict[str, Any], now: dict[str, str] | None = None) -> str | None:
    """What differs between the versions a run started with and ``now`` (this process's by
    default), among those that shape its trials ("mujoco 4.0.1 → 4.1.0"); None where nothing
    does, or where either side did not record them (a run or session from before they were)."""
    then, now = doc.get("versions") or {}, versions() if now is None else now
    changed = [
        f"{k} {then[k]} → {now[k]}" for k in SHAPING if k in then and k in now and then[k] != now[k]
    ]
    return ", ".join(changed) or None


def write(
    run_dir: Path,
    config: RunConfig,
    *,
    created: str | None = None,
    sessions: list[dict[str, Any]] | None = None,
    started_with: dict[str, str] | None = None,
) -> None:
    """Write ``run.toml``; a resumed run keeps the time it was ``created``, its sessions and
    the versions it ``started_with`` (each session records its own)."""
    doc: dict[str, Any] = {
        "run_id": config.run_id,
        "created": created or dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
        "seed": config.seed,
        "timestep": config.timestep,
        "trials": config.trials,
        "rounds": list(config.budget_rounds),
        "skills": list(config.skills),
        "morphology": {
            "name": config.morphology.name,
            "digest": config.morphology.digest,
            "source": config.morphology.source,
            "values": _toml_safe(config.morphology.to_dict()),
        },
        "versions": started_with or versions(),
    }
    if config.plan:
        doc["curriculum"] = [dict(e) for e in config.plan]
    if sessions:
        doc["sessions"] = sessions
    write_text(run_dir / RUN_TOML, tomli_w.dumps(doc))


def new_session() -> dict[str, Any]:
    """A process starting to write the run, now, and the versions it runs with. The report's
    wall time is the sum of the sessions' own (each from its start to the last batch before the
    next began), not the span from the first batch to the last across the nights between."""
    return {
        "started": dt.datetime.now(dt.UTC).isoformat(timespec="milliseconds"),
        "versions": versions(),
    }


def add_session(run_dir: Path) -> None:
    """Note a :func:`new_session` in the run's ``run.toml``."""
    doc = read(run_dir)
    doc["sessions"] = [*doc.get("sessions", []), new_session()]
    write_text(Path(run_dir) / RUN_TOML, tomli_w.dumps(doc))


def read(run_dir: Path) -> dict[str, Any]:
    path = Path(run_dir) / RUN_TOML
    if not path.is_file():
        raise RunError(
            f"{run_dir} is not a run folder (no {RUN_TOML}); start one with acrocur learn"
        )
    doc = documents.read_toml(path, RunError, "run.toml")
    for key in REQUIRED:
        if key not in doc:
            raise RunError(f"{path}: field {key!r} is missing; is this a run folder?")
    _check_fields(doc, path)
    return doc


def _check_fields(doc: dict[str, Any], path: Path) -> None:
    """Refuse a run.toml whose fields are not what acrocur wrote: an edit there would
    continue the run under settings its rows were not made with."""

    def bad(key: str, want: str) -> RunError:
        return RunError(
            f"{path}: field {key!r} is {doc[key]!r}, not {want}; was it edited? Restore the "
            f"value the run was started with (its rows hold it)"
        )

    if not isinstance(doc["run_id"], str):
        raise bad("run_id", "a string")
    if not whole(doc["seed"]) or not 0 <= doc["seed"] <= INT64_MAX:
        raise bad("seed", f"a whole number in [0, {INT64_MAX}]")
    step = doc["timestep"]
    if not isinstance(step, float) or not TIMESTEP_RANGE[0] <= step <= TIMESTEP_RANGE[1]:
        raise bad("timestep", f"a time step in [{TIMESTEP_RANGE[0]}, {TIMESTEP_RANGE[1]}] s")
    if not whole(doc["trials"]) or doc["trials"] < 1:
        raise bad("trials", "a whole number of at least 1")
    rounds = doc.get("rounds", [doc["trials"]])
    if not isinstance(rounds, list) or not rounds or not all(whole(r) for r in rounds):
        raise bad("rounds", "a list of whole numbers")
    if not isinstance(doc["skills"], list) or not all(isinstance(k, str) for k in doc["skills"]):
        raise bad("skills", "a list of skill names")
    body = doc["morphology"]
    fields = (("name", str), ("digest", str), ("values", dict))
    if not isinstance(body, dict) or not all(isinstance(body.get(k), t) for k, t in fields):
        raise RunError(f"{path}: [morphology] lacks its name, digest or values; was it edited?")
    plan = doc.get("curriculum", [])
    if not isinstance(plan, list) or not all(isinstance(e, dict) for e in plan):
        raise bad("curriculum", "a list of [[curriculum]] tables")
    args = (body["digest"], doc["seed"], doc["timestep"])
    ids = (identity(*args, rounds[0], doc["skills"], plan), _legacy_identity(*args))
    if doc["run_id"] not in ids:
        raise RunError(
            f"{path}: its run_id {doc['run_id']} is not that of its body, seed, time step, "
            f"budget, skills and curriculum; was it edited? Restore the values the run was "
            f"started with: its rows were made with them"
        )


def stored_rounds(doc: dict[str, Any]) -> tuple[int, ...]:
    """The budget's rounds a run recorded (a run from before rounds: its one budget)."""
    return tuple(doc.get("rounds") or [doc["trials"]])


def stored_morphology(doc: dict[str, Any]) -> Morphology:
    """The body exactly as the run recorded it."""
    m = doc["morphology"]
    return morphology_mod.from_dict(m["values"], source=f"run.toml ({m.get('source', '')})")


def check_compatible(doc: dict[str, Any], config: RunConfig, run_dir: Path) -> None:
    """Refuse to continue a run under other settings than it was started with."""
    stored = doc["morphology"]
    if stored["digest"] != config.morphology.digest:
        raise RunError(
            f"{run_dir} was started with body {stored['name']} (digest {stored['digest']}); "
            f"this asks for {config.morphology.name} (digest {config.morphology.digest})"
        )
    for key, asked in (("seed", config.seed), ("timestep", config.timestep)):
        if doc[key] != asked:
            raise RunError(f"{run_dir} was started with {key} {doc[key]}; this asks for {asked}")


def _toml_safe(d: dict[str, Any]) -> dict[str, Any]:
    """TOML has no tuples and no None; lists and omitted keys stand for them."""
    out: dict[str, Any] = {}
    for k, v in d.items():
        if v is None:
            continue
        if isinstance(v, dict):
            out[k] = _toml_safe(v)
        elif isinstance(v, tuple):
            out[k] = list(v)
        else:
            out[k] = v
    return out
