"""Seeding: one episode seed gives the scenario variant (candidate locations, for built-ins), the
true world (``rng([seed, 1])``), the solver's RNG (``rng([seed, 2])``), the belief's (``rng([seed,
3])``: its particles, where the worlds are too many to enumerate) and the simulated robot's noise
(``rng([seed, 4])``: what its sensor misses and which grasps slip), each from its own stream. The
true world and the robot's noise therefore depend only on the seed and the scenario, never on the
algorithm: every algorithm meets the same worlds and the same sensor (common random numbers).
"""

from __future__ import annotations

import numpy as np

from portal_service.model.problem import Problem


def world_rng(seed: int) -> np.random.Generator:
    return np.random.default_rng([seed, 1])


def solver_rng(seed: int) -> np.random.Generator:
    return np.random.default_rng([seed, 2])


def belief_rng(seed: int) -> np.random.Generator:
    return np.random.default_rng([seed, 3])


def noise_rng(seed: int) -> np.random.Generator:
    return np.random.default_rng([seed, 4])


def draw_world(problem: Problem, seed: int) -> int:
    return problem.sample_world(world_rng(seed))
