"""Beliefs: the particle multiset of a history, and the exact set of worlds consistent with it.

Transitions are deterministic, so two particles that are the same state stay the same state:
a particle set is kept as a multiset (state -> count). That is exactly the paper's unweighted
particle filter, with each distinct state simulated once and weighted by its count.

:class:`WorldFilter` follows every world that is still consistent with the real history (its
current state and prior probability). It is exact, so a depleted particle set is refilled from
it, never a crash.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from portal_service.errors import BeliefError

from portal_service.model.problem import Problem
from portal_service.model.simulator import Simulator

# The exact filter enumerates worlds up to this many; above it, refills use rejection sampling.
EXACT_WORLD_LIMIT = 200_000


@dataclass
class ParticleBelief:
    """A multiset of particles (states). Iteration order is insertion order, so it is stable."""

    counts: dict[int, int] = field(default_factory=dict)
    total: int = 0

    def add(self, state: int, n: int = 1) -> None:
        self.counts[state] = self.counts.get(state, 0) + n
        self.total += n

    def __len__(self) -> int:
        return self.total

    def distinct(self) -> int:
        return len(self.counts)

    def items(self):
        return self.counts.items()

    def sample(self, rng: np.random.Generator) -> int:
        """One particle, uniformly among the multiset's members."""
        pick = int(rng.integers(self.total))
        for state, n in self.counts.items():
            if pick < n:
                return state
            pick -= n
        raise AssertionError("unreachable: pick < total")

    def probabilities(self) -> tuple[list[int], np.ndarray]:
        states = list(self.counts)
        weights = np.array([self.counts[s] for s in states], dtype=float)
        return states, weights / weights.sum()


class WorldFilter:
    """The worlds consistent with the real history, each with its current state (exact)."""

    def __init__(self, problem: Problem, simulator: Simulator, exact_limit: int = EXACT_WORLD_LIMIT):
        self.problem = problem
        self.sim = simulator
        self.history: list[tuple[int, int]] = []
        self.exact = problem.n_worlds <= exact_limit
        if self.exact:
            worlds = list(problem.iter_worlds())
            self.worlds = np.array([w for w, _p, _s in worlds], dtype=np.int64)
            self.prior = np.array([p for _w, p, _s in worlds], dtype=float)
            self.states = [s for _w, _p, s in worlds]
        else:
            self.worlds = np.zeros(0, dtype=np.int64)
            self.prior = np.zeros(0)
            self.states = []

    def update(self, action: int, observation: int) -> None:
        """Keep the worlds whose simulated observation matches the real one."""
        self.history.append((action, observation))
        if not self.exact:
            return
        keep, states = [], []
        for i, s in enumerate(self.states):
            step = self.sim.step(s, action)
            if step.observation == observation:
                keep.append(i)
                states.append(step.state)
        self.worlds = self.worlds[keep]
        self.prior = self.prior[keep]
        self.states = states

    def __len__(self) -> int:
        return len(self.states)

    def posterior(self) -> np.ndarray:
        return self.prior / self.prior.sum()

    def distribution(self) -> dict[int, float]:
        """Current state -> probability (worlds that became the same state are merged)."""
        out: dict[int, float] = {}
        for s, p in zip(self.states, self.posterior()):
            out[s] = out.get(s, 0.0) + float(p)
        return out

    def most_likely(self) -> tuple[int, int]:
        """(world index, current state) of the most probable consistent world; ties: lowest index."""
        i = int(np.argmax(self.prior))
        return int(self.worlds[i]), self.states[i]

    def _replay(self, state: int) -> int | None:
        for action, observation in self.history:
            step = self.sim.step(state, action)
            if step.observation != observation:
                return None
            state = step.state
        return state

    def sample(self, n: int, rng: np.random.Generator, max_tries: int = 100_000) -> ParticleBelief:
        """n particles from the posterior; exact when enumerated, else rejection from the prior."""
        belief = ParticleBelief()
        if self.exact:
            if not self.states:
                raise BeliefError("no world is consistent with the history")
            picks = rng.choice(len(self.states), size=n, p=self.posterior())
            for i in picks:
                belief.add(self.states[int(i)])
            return belief
        tries = 0
        while len(belief) < n and tries < max_tries:
            tries += 1
            state = self._replay(self.problem.initial_state(self.problem.sample_world(rng)))
            if state is not None:
                belief.add(state)
        if not len(belief):
            raise BeliefError("rejection sampling found no world consistent with the history")
        return belief
