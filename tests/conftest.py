"""Shared fixtures: the real bodies, the real MuJoCo, and one small learned run."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from acrocur import learning, morphology

SMALL_RUN = dict(morphology="C1", trials=240, skills=["hop"], seed=3, timestep=None)


def load_script(name: str):
    """``scripts/NAME.py`` or ``scripts/probes/NAME.py`` as a module (neither is a package)."""
    import importlib.util

    scripts = Path(__file__).resolve().parent.parent / "scripts"
    path = scripts / f"{name}.py"
    if not path.exists():
        path = scripts / "probes" / f"{name}.py"
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def full_turns_before(trials, first: int) -> set[int]:
    """Ids of the (spec, outcome) ``trials`` before trial ``first`` that turned the figure
    once (within the full-turn slack): the landings a skill's own R is fitted on."""
    from acrocur.skills.sequence import FULL_TURN_SLACK

    return {
        s.trial_id
        for s, o in trials
        if s.trial_id < first
        and abs(abs(o.achieved.get("turn", 0.0)) - 2 * math.pi) <= FULL_TURN_SLACK
    }


@pytest.fixture(scope="session")
def c1() -> morphology.Morphology:
    return morphology.resolve("C1")


def learn_small(
    run_dir: Path,
    *,
    workers: int = 2,
    backend: str = "local",
    robust_requests: int = 0,
    **overrides,
) -> Path:
    """A small run; its skills' robust reliability is measured over ``robust_requests``
    requests (none by default: tests/test_perform.py measures it)."""
    config, entries = learning.plan_run(run_dir, **{**SMALL_RUN, **overrides})
    learning.learn(
        run_dir,
        config,
        entries,
        workers=workers,
        backend=backend,
        robust_requests=robust_requests,
    )
    return run_dir


@pytest.fixture(scope="session")
def learned_run(tmp_path_factory) -> Path:
    """A 240-trial hop run on C1: small, but every phase runs and a model is written."""
    return learn_small(tmp_path_factory.mktemp("runs") / "c1")


ROBUST = 20  # requests per skill in hop_and_flip_run (a real run: robust.REQUESTS)


@pytest.fixture(scope="session")
def hop_and_flip_run(tmp_path_factory) -> Path:
    """Hop, then flip, 240 trials each, their robust reliability measured over ROBUST requests:
    small, but flip's phases all run on hop's model. Shared by tests/test_flip.py and
    tests/test_perform.py (performs add rows of skill 'perform' to its log)."""
    return learn_small(
        tmp_path_factory.mktemp("runs") / "flip",
        skills=["hop", "flip"],
        trials=480,
        robust_requests=ROBUST,
    )


# hop_flip_skill_run's plan, which a resume of it asks for again
HOP_FLIP_PLAN = dict(skills=["hop", "flip", "hop-flip"], trials=1440, seed=4)


@pytest.fixture(scope="session")
def hop_flip_skill_run(tmp_path_factory) -> Path:
    """Hop (240), flip (240), then hop-flip (960 trials): hop-flip's phases on real models, its
    points qualified from real starts, and jumps to traverse with. Seed 4: seed 3's verifies
    hop-flips none of which rehearses a success."""
    return learn_small(tmp_path_factory.mktemp("runs") / "hopflip", **HOP_FLIP_PLAN)
