"""Replay: a logged trial simulated again from its row alone, and compared with the log.

A row holds everything its trial depends on: the skill, the action, the initial condition and
the request, the body's digest, the run's seed and the time step. Replaying it must give the
logged outcome bit for bit; where it does not, the first difference says what changed (a body
file edited since, another MuJoCo). Replays can record the motion, for pictures and videos.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from acrocur import experience_log, morphology, run_folder
from acrocur.morphology import Morphology
from acrocur.run_folder import RunError
from acrocur.runner import TrialEvaluator
from acrocur.simulator import Frames
from acrocur.trial import TrialOutcome, TrialSpec


@dataclass(frozen=True)
class Motion:
    """A trial's motion, sampled at every physics step."""

    times: np.ndarray  # (n,) s
    qpos: np.ndarray  # (n, nq) the model's generalized positions (m, rad)

    @staticmethod
    def recorder() -> Frames:
        """An observer keeping (time, qpos) after every step, for :meth:`of`."""
        return Frames(lambda d: (d.time, d.qpos.copy()))

    @classmethod
    def of(cls, frames: Frames) -> Motion:
        """From the frames of a :meth:`recorder`."""
        return cls(np.array([t for t, _ in frames.frames]), np.array([q for _, q in frames.frames]))

    @property
    def duration(self) -> float:
        return float(self.times[-1] - self.times[0]) if len(self.times) else 0.0


@dataclass(frozen=True)
class Replay:
    spec: TrialSpec
    row: dict[str, Any]
    morph: Morphology
    timestep: float  # s
    stored: TrialOutcome
    replayed: TrialOutcome
    difference: str | None  # the first difference, None when the replay is exact
    motion: Motion | None


def simulate(
    morph: Morphology, timestep: float, spec: TrialSpec, *, record: bool = False
) -> tuple[TrialOutcome, Motion | None]:
    """Run one trial; with ``record``, keep its motion (on the reference stepper, which gives
    the same trial as the chunked one)."""
    evaluator = TrialEvaluator(morph, timestep)
    frames = Motion.recorder()
    if record:
        evaluator.sim.observer = frames
    outcome = evaluator.evaluate(spec)
    return outcome, Motion.of(frames) if record else None


def replay(
    run_dir: Path,
    trial_id: int,
    *,
    body: str | None = None,
    stored_body: bool = False,
    record: bool = False,
) -> Replay:
    """Simulate logged trial ``trial_id`` again and compare it with its row.

    The body is the run's body file as it is now (so an edited file is caught), ``body`` if
    given (a name or a file), or with ``stored_body`` the copy of its values in ``run.toml``."""
    doc = run_folder.read(run_dir)
    try:
        spec, stored, row = experience_log.read_trial(run_dir, trial_id)
    except KeyError:
        raise RunError(f"{run_dir} has no trial {trial_id}") from None
    if spec.skill == experience_log.TRAVERSE:
        raise RunError(
            f"trial {trial_id} is a traversal, which replay does not re-run: cross its terrain "
            f"again (acrocur traverse {run_dir} --terrain FILE, the terrain in its chain column) "
            f"for the same traversal"
        )
    morph = _body(doc, body=body, stored_body=stored_body)
    if morph.digest != row["morphology_digest"]:
        difference = (
            f"body: trial {trial_id} ran on {row['morphology']} with digest "
            f"{row['morphology_digest']}; {morph.source} now gives digest {morph.digest} "
            f"(the body changed since; --stored-body replays with the run's own copy)"
        )
        return Replay(spec, row, morph, row["timestep"], stored, stored, difference, None)
    replayed, motion = simulate(morph, row["timestep"], spec, record=record)
    difference = first_difference(stored, replayed)
    ran_with, now = doc.get("versions", {}).get("mujoco"), run_folder.versions()["mujoco"]
    if difference and ran_with and ran_with != now:
        difference += f" (the run used MuJoCo {ran_with}, this is {now})"
    return Replay(spec, row, morph, row["timestep"], stored, replayed, difference, motion)


def _body(doc: dict[str, Any], *, body: str | None, stored_body: bool) -> Morphology:
    if stored_body:
        return run_folder.stored_morphology(doc)
    if body is not None:
        return morphology.resolve(body)
    source = doc["morphology"].get("source", "")
    if source and Path(source).is_file():
        return morphology.load_file(source)
    # The file is gone (another machine, a moved checkout): the run's own copy is all there is.
    return run_folder.stored_morphology(doc)


def first_difference(stored: TrialOutcome, replayed: TrialOutcome) -> str | None:
    """The first field in which two outcomes differ, as 'field: stored X, replayed Y'."""
    for name in ("success", "failure", "steps", "sim_time"):
        a, b = getattr(stored, name), getattr(replayed, name)
        if a != b:
            return f"{name}: stored {a!r}, replayed {b!r}"
    for key in sorted(set(stored.achieved) | set(replayed.achieved)):
        a, b = stored.achieved.get(key), replayed.achieved.get(key)
        if not _same(a, b):
            return f"achieved {key}: stored {a!r}, replayed {b!r}"
    if len(stored.landings) != len(replayed.landings):
        return f"landings: stored {len(stored.landings)}, replayed {len(replayed.landings)}"
    for a, b in zip(stored.landings, replayed.landings, strict=True):
        for name in ("takeoff_time", "takeoff_foot_x", "peak_height"):
            if not _same(getattr(a, name), getattr(b, name)):
                return (
                    f"landing {a.index} {name}: stored {getattr(a, name)!r}, "
                    f"replayed {getattr(b, name)!r}"
                )
        if a.state != b.state:
            fields = a.state.__dataclass_fields__
            field = next(f for f in fields if getattr(a.state, f) != getattr(b.state, f))
            return (
                f"landing {a.index} state {field}: stored {getattr(a.state, field)!r}, "
                f"replayed {getattr(b.state, field)!r}"
            )
    return None


def _same(a: Any, b: Any) -> bool:
    """Equal, NaN included (a NaN measure replays as NaN)."""
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return a == b


def outcome_dict(outcome: TrialOutcome) -> dict[str, Any]:
    """What ``--json`` shows of an outcome."""
    return {
        "success": outcome.success,
        "failure": outcome.failure,
        "achieved": dict(outcome.achieved),
        "landings": len(outcome.landings),
        "sim_time": outcome.sim_time,
        "steps": outcome.steps,
    }
