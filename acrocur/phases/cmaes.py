"""CMA-ES (the ``cma`` package) as every search here starts it: in the unit cube, its random
numbers from a generator of its own, so a phase's seed fixes its every sample."""

from __future__ import annotations

import math
import warnings

import numpy as np

with warnings.catch_warnings():
    warnings.simplefilter("ignore")  # cma warns when matplotlib is missing; we never plot
    import cma


def start(x0: np.ndarray, sigma: float, popsize: int, seed: tuple[int, ...]):
    """A CMA-ES at ``x0`` with step ``sigma`` (unit-cube coordinates), bounded to [0, 1],
    drawing from ``numpy.random.default_rng(seed)``."""
    rng = np.random.default_rng(list(seed))
    return cma.CMAEvolutionStrategy(
        x0,
        sigma,
        {
            "bounds": [0.0, 1.0],
            "popsize": popsize,
            "seed": math.nan,  # leave numpy's global generator alone
            "randn": lambda *shape: rng.standard_normal(shape),
            "verbose": -9,
        },
    )
