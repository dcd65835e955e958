"""Hop's performed range: the hop speeds a perform reaches from rest and hops on from.

The hop model's verified range is where its actions, each repeated from rest, hop steady
(``phases/generalize.py``). Above a speed such a hop keeps speeding up until it falls (on C1
about 1.2-1.6 m/s), so the model verifies no faster one; yet the gait library's gaits
(``gait_search.py``), each hop corrected by its feedback, hold faster hops, and a perform hops
on them (``skills/perform.py``: the run-up at the model's fastest, then a ramp of the gait).
And a speed a perform reaches may be one it cannot hop on from: a ramp down from the library's
fastest gaits can fall. So hop's range, as performs, robust requests and their starts use it,
is verified by performs: ``REQUESTS`` speeds uniform over the model's range and the library's
together (its two ends among them), each ``HOPS`` hops from rest and then ``HOPS`` at another
speed drawn so; the performed range is the widest interval of the first speeds in which at
least ``RELIABILITY`` came within the hop's tolerance at both, as generalize verifies. The
model's answers, every trial's hops from rest and the approach speeds a hop-flip or hop-roll
learns from stay the verified range's.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from acrocur import perform
from acrocur.phases.generalize import RELIABILITY, widest_reliable
from acrocur.run_models import GAITS
from acrocur.skill_model import model_path, read
from acrocur.skills.hop import Hop
from acrocur.skills.perform import DEFAULT_HOPS

REQUESTS = 100  # performs the range is verified over (as many as robust reliability)
HOPS = DEFAULT_HOPS  # hops each speed is measured over


def verify(run_dir: Path, runner, *, seed: tuple[int, ...], n: int = REQUESTS) -> dict[str, Any]:
    """The performed range of the run's hop model, from ``n`` performs on ``runner`` (seeded
    by ``seed``): {"range": [lo, hi] (m/s), "requests", "on_target", "seed"}; no "range" where
    no interval held, and no requests where the model has no verified range or no gaits."""
    skills = perform.run_skills(run_dir, {"hop"})
    hop = skills.models["hop"]
    path = model_path(run_dir, GAITS)  # built by run_skills, where the hop model has gaits
    if hop.verified is None or not path.is_file():
        return {"requests": 0, "on_target": 0, "seed": list(seed)}
    lo, hi = hop.verified[0], max(hop.verified[1], read(path, kind="gaits").speeds[-1])
    rng = np.random.default_rng(seed)
    speeds = sorted([lo, hi, *(float(v) for v in rng.uniform(lo, hi, n - 2))])
    after = [float(v) for v in rng.uniform(lo, hi, n)]
    specs = []
    for k, (v, w) in enumerate(zip(speeds, after, strict=True)):
        links = [f"hop:speed={v!r},hops={HOPS}", f"hop:speed={w!r},hops={HOPS}"]
        chain = perform.resolve(perform.parse(links), skills.models)
        specs.append(perform.spec_of(chain, skills, trial_id=k, phase="performed"))
    outcomes = runner.run(specs)
    hits = [on_target(o, v, w) for o, v, w in zip(outcomes, speeds, after, strict=True)]
    out: dict[str, Any] = {"requests": n, "on_target": int(sum(hits)), "seed": list(seed)}
    held = widest_reliable(list(zip(speeds, hits, strict=True)), RELIABILITY)
    if held is not None:
        out["range"] = [speeds[held[0]], speeds[held[1]]]
    return out


def on_target(outcome, *speeds: float) -> bool:
    """Whether a perform of hop links stood and hopped each within the hop's tolerance of its
    speed of ``speeds`` (m/s)."""
    got = [outcome.achieved.get(f"speed_{k}") for k in range(1, len(speeds) + 1)]
    tolerance = Hop.tolerance["speed"]
    return outcome.success and all(
        g is not None and abs(g - v) <= tolerance for g, v in zip(got, speeds, strict=True)
    )
