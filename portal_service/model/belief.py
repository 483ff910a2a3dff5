"""Beliefs: the particle multiset of a search-tree node, and the episode's belief over worlds.

:class:`ParticleBelief` is B(h) of a tree node: a multiset of states (state -> count). Two
particles that are the same state stay the same state under the same action and observation, so
each distinct state is simulated once and weighted by its count.

:class:`WorldBelief` is the episode's belief: every possible world with its weight, given the
real history. Where the worlds can be enumerated (at most ``exact_limit``) it is exact Bayes:

    b'(w) = b(w) P(o | s_w, a)          (then normalised),

with ``P(o | s, a)`` and the world's next state from the one observation model
(:meth:`~portal_service.model.observation.ObservationModel.outcome`); a world whose likelihood is
0 is dropped. Beyond that it is a set of weighted particles (worlds drawn from the prior),
weighed the same way, resampled when their effective number falls under half and reinvigorated
with fresh worlds drawn from the posterior by rejection (a prior world replayed through the
history and kept with probability equal to its likelihood) when too few distinct ones are left.

An observation that no world explains (the model says it cannot happen: a sensor reporting
what the model does not allow) is never fatal: the belief keeps the worlds that disagree with it
on the fewest atoms, with their weights, reads ``failed`` as "no effect" and anything else as
"it happened", and counts the surprise (:attr:`WorldBelief.surprises`) so the caller can report it.

There is one belief per episode; the solvers read it (their context holds it) and the episode
loop updates it, once per real step.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from portal_service.errors import BeliefError
from portal_service.model.observation import ObservationModel
from portal_service.model.problem import Problem

# The belief is exact up to this many worlds; above it, weighted particles.
EXACT_WORLD_LIMIT = 200_000
# Weighted particles beyond the exact limit, and the fewest distinct ones kept before fresh
# worlds are drawn from the posterior.
BELIEF_PARTICLES = 4096
MIN_DISTINCT = 64
REJECTION_TRIES = 100_000


@dataclass
class ParticleBelief:
    """A multiset of particles (states). Iteration order is insertion order, so it is stable.

    Counts are ints while every step is deterministic; under a noisy observation model a node's
    particles carry weights (a count times the likelihood of the node's observation), floats."""

    counts: dict[int, float] = field(default_factory=dict)
    total: float = 0

    def add(self, state: int, n: float = 1) -> None:
        self.counts[state] = self.counts.get(state, 0) + n
        self.total += n

    def __len__(self) -> int:
        return self.total

    def distinct(self) -> int:
        return len(self.counts)

    def items(self):
        return self.counts.items()

    def sample(self, rng: np.random.Generator) -> int:
        """One particle, uniformly among the multiset's members (by weight, when weighted)."""
        total = self.total
        pick = int(rng.integers(total)) if isinstance(total, int) else float(rng.random()) * total
        state = None
        for state, n in self.counts.items():
            if pick < n:
                return state
            pick -= n
        if state is None:
            raise BeliefError("an empty particle belief has no particle to draw")
        return state  # a float pick past the sum by rounding: the last

    def probabilities(self) -> tuple[list[int], np.ndarray]:
        states = list(self.counts)
        weights = np.array([self.counts[s] for s in states], dtype=float)
        return states, weights / weights.sum()


@dataclass(frozen=True)
class Surprise:
    """An observation no world of the belief explained, and how the belief recovered."""

    step: int  # 1-based index of the real step
    action: int
    observation: int
    disagreement: int  # atoms (or the failure flag) the closest worlds disagree on
    kept: int  # worlds (or particles) kept


class WorldBelief:
    """The episode's belief over worlds, weighed by the observation model (see the module doc)."""

    def __init__(self, problem: Problem, model: ObservationModel, exact_limit: int = EXACT_WORLD_LIMIT,
                 particles: int = BELIEF_PARTICLES, rng: np.random.Generator | None = None):
        self.problem = problem
        self.model = model
        self.sim = model.sim
        self.history: list[tuple[int, int]] = []
        self.surprised: list[Surprise] = []
        self.exact = problem.n_worlds <= exact_limit
        self._rng = rng if rng is not None else np.random.default_rng(0)
        self._particles = particles
        if self.exact:
            worlds = list(problem.iter_worlds())
            self.worlds = np.array([w for w, _p, _s in worlds], dtype=np.int64)
            self.weights = np.array([p for _w, p, _s in worlds], dtype=float)
            self.states = [s for _w, _p, s in worlds]
        else:
            drawn = [problem.sample_world(self._rng) for _ in range(particles)]
            self.worlds = np.array(drawn, dtype=np.int64)
            self.weights = np.ones(particles, dtype=float)
            self.states = [problem.initial_state(w) for w in drawn]

    # ---- the update ----------------------------------------------------------------------------

    def update(self, action: int, observation: int) -> Surprise | None:
        """Weigh every world by the likelihood of the real ``observation`` after ``action``;
        returns the surprise if no world explained it (the belief has then recovered)."""
        self.history.append((action, observation))
        outcome = self.model.outcome
        keep, states, likelihoods = [], [], []
        for i, s in enumerate(self.states):
            nxt, p = outcome(s, action, observation)
            if p > 0.0:
                keep.append(i)
                states.append(nxt)
                likelihoods.append(p)
        if keep:
            self._keep(keep, states, np.array(likelihoods))
            if not self.exact:
                self._maintain()
            return None
        if not self.exact and self._reinvigorate(replace=True):
            return None
        return self._recover(action, observation)

    def _keep(self, keep: list[int], states: list[int], likelihoods: np.ndarray) -> None:
        self.worlds = self.worlds[keep]
        self.weights = self.weights[keep] * likelihoods
        self.states = states

    def _recover(self, action: int, observation: int) -> Surprise:
        """No world explains the observation: keep those that disagree with it least."""
        read = [self.model.disagreement(s, action, observation) for s in self.states]
        least = min(d for _s, d in read)
        keep = [i for i, (_s, d) in enumerate(read) if d == least]
        self.worlds = self.worlds[keep]
        self.weights = self.weights[keep]
        self.states = [read[i][0] for i in keep]
        surprise = Surprise(len(self.history), action, observation, least, len(keep))
        self.surprised.append(surprise)
        return surprise

    # ---- weighted particles (beyond the exact limit) ------------------------------------------

    def _maintain(self) -> None:
        weights = self.weights / self.weights.sum()
        if 1.0 / float(np.sum(weights ** 2)) < len(weights) / 2:
            picks = self._systematic(weights, self._particles)
            self.worlds = self.worlds[picks]
            self.states = [self.states[int(i)] for i in picks]
            self.weights = np.ones(len(picks), dtype=float)
        if len(set(self.states)) < min(MIN_DISTINCT, self._particles, self.problem.n_worlds):
            self._reinvigorate(replace=False)

    def _systematic(self, weights: np.ndarray, n: int) -> np.ndarray:
        positions = (self._rng.random() + np.arange(n)) / n
        return np.minimum(np.searchsorted(np.cumsum(weights), positions), len(weights) - 1)

    def _replay(self, world: int) -> int | None:
        """The state of ``world`` after the history, or None; kept with its likelihood's chance
        (so the worlds kept are draws from the posterior). Surprise steps are read as the
        recovery read them."""
        state = self.problem.initial_state(world)
        surprises = {s.step for s in self.surprised}
        for step, (action, observation) in enumerate(self.history, 1):
            if step in surprises:
                state, _d = self.model.disagreement(state, action, observation)
                continue
            state, p = self.model.outcome(state, action, observation)
            if p <= 0.0 or (p < 1.0 and self._rng.random() >= p):
                return None
        return state

    def _reinvigorate(self, replace: bool) -> bool:
        """Add posterior draws (all the particles if ``replace``); whether any was found."""
        want = self._particles if replace else max(1, self._particles // 4)
        worlds, states = [], []
        for _ in range(min(REJECTION_TRIES, 50 * want)):
            if len(worlds) >= want:
                break
            world = self.problem.sample_world(self._rng)
            state = self._replay(world)
            if state is not None:
                worlds.append(world)
                states.append(state)
        if not worlds:
            return False
        mean = 1.0 if replace or not len(self.weights) else float(self.weights.mean())
        if replace:
            self.worlds, self.states, self.weights = np.array(worlds, dtype=np.int64), states, np.ones(len(worlds))
        else:
            self.worlds = np.concatenate([self.worlds, np.array(worlds, dtype=np.int64)])
            self.states = self.states + states
            self.weights = np.concatenate([self.weights, np.full(len(worlds), mean)])
        return True

    # ---- reading it ----------------------------------------------------------------------------

    def __len__(self) -> int:
        return len(self.states)

    @property
    def surprises(self) -> int:
        return len(self.surprised)

    def posterior(self) -> np.ndarray:
        return self.weights / self.weights.sum()

    def distribution(self) -> dict[int, float]:
        """Current state -> probability (worlds that became the same state are merged)."""
        out: dict[int, float] = {}
        for s, p in zip(self.states, self.posterior()):
            out[s] = out.get(s, 0.0) + float(p)
        return out

    def most_likely(self) -> tuple[int, int]:
        """(world index, current state) of the most probable world; ties: the first."""
        i = int(np.argmax(self.weights))
        return int(self.worlds[i]), self.states[i]

    def goal_reached(self) -> bool:
        """The goal holds in every world the belief holds (the robot knows it is done)."""
        is_goal = self.sim.is_goal
        return bool(self.states) and all(is_goal(s) for s in self.states)

    def by_entity(self) -> list[tuple[str, list[tuple[tuple[str, ...], float]]]]:
        """Each entity with the probability of each of its candidates."""
        post = self.posterior()
        sums = [[0.0] * r for r in self.problem.radix]
        for world, p in zip(self.worlds, post):
            for i, d in enumerate(self.problem.world_choice(int(world))):
                sums[i][d] += float(p)
        return [(ent.name, [(c.facts, p) for c, p in zip(ent.candidates, probs)])
                for ent, probs in zip(self.problem.uncertainty.entities, sums)]

    def allocate(self, n: int) -> "ParticleBelief":
        """n particles split among the belief's states in proportion to their probability, no
        draw: each state gets floor(n p), and the particles left go one each to the largest
        remainders (ties: the first state). The belief to within 1/n, where a draw of n has a
        standard error of sqrt(p (1 - p) / n) per state."""
        if not self.states:
            raise BeliefError("the belief holds no world")
        distribution = self.distribution()
        shares = [(state, n * p) for state, p in distribution.items()]
        counts = {state: int(share) for state, share in shares}
        left = n - sum(counts.values())
        by_remainder = sorted(range(len(shares)), key=lambda i: -(shares[i][1] - counts[shares[i][0]]))
        for i in by_remainder[:left]:
            counts[shares[i][0]] += 1
        belief = ParticleBelief()
        for state, count in counts.items():
            if count:
                belief.add(state, count)
        return belief

    def sample(self, n: int, rng: np.random.Generator) -> "ParticleBelief":
        """n particles drawn from the belief with ``rng``."""
        if not self.states:
            raise BeliefError("the belief holds no world")
        belief = ParticleBelief()
        picks = rng.choice(len(self.states), size=n, p=self.posterior())
        for i in picks:
            belief.add(self.states[int(i)])
        return belief
