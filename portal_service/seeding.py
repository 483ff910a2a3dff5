"""Seeding: one episode seed gives the scenario variant (candidate locations, for built-ins), the
true world (``rng([seed, 1])``) and the solver's RNG (``rng([seed, 2])``), each from its own
stream. The true world therefore depends only on the seed and the scenario, never on the
algorithm: every algorithm meets the same worlds (common random numbers).
"""

from __future__ import annotations

import numpy as np

from portal_service.model.problem import Problem


def world_rng(seed: int) -> np.random.Generator:
    return np.random.default_rng([seed, 1])


def solver_rng(seed: int) -> np.random.Generator:
    return np.random.default_rng([seed, 2])


def draw_world(problem: Problem, seed: int) -> int:
    return problem.sample_world(world_rng(seed))
