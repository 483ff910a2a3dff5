"""The generative model ``step(s, a) -> (s', o, r)`` shared by every solver and the robot.

Observation rule (the README states it for users): after action ``a`` in state ``s``,

- if ``a`` is applicable in ``s``, the next state is ``s'`` = apply(a, s) and the observation is
  the set of atoms that ``a``'s ``[[observe]]`` rules reveal *and that hold in* ``s'`` (so a
  ``sense`` in an empty cell observes "none of them");
- if ``a`` is not applicable (the robot acted on a wrong belief), it fails: the state does not
  change and the observation is just "failed".

Either way the reward is -1: every action costs one step. Observations are ints: bit 0 is the
failure flag, the other bits are the revealed atoms shifted by one, so they hash and compare
cheaply, and two observations are equal exactly when they reveal the same atoms.
"""

from __future__ import annotations

from typing import NamedTuple

from portal_service.model.problem import Problem

FAILED = 1
STEP_REWARD = -1.0


class Step(NamedTuple):
    state: int
    observation: int
    reward: float


class Simulator:
    """Deterministic simulator over a grounded :class:`Problem`; states are int bitsets."""

    def __init__(self, problem: Problem):
        self.problem = problem
        task = problem.task
        self.actions = task.actions
        self._pre = tuple(a.pre for a in task.actions)
        self._pre_neg = tuple(a.pre_neg for a in task.actions)
        self._keep = tuple(~a.delete for a in task.actions)
        self._add = tuple(a.add for a in task.actions)
        self._obs = problem.observation_masks
        self._goal_pos, self._goal_neg = task.goal_pos, task.goal_neg
        # Successor generator: each action hangs under one of its precondition atoms (the one
        # shared by the fewest actions), so only actions under a true atom are checked.
        counts = [0] * task.n_atoms
        for a in task.actions:
            for i in range(task.n_atoms):
                if a.pre >> i & 1:
                    counts[i] += 1
        self._anchored: dict[int, list[int]] = {}
        self._unanchored: list[int] = []
        for a in task.actions:
            atoms = [i for i in range(task.n_atoms) if a.pre >> i & 1]
            if atoms:
                anchor = min(atoms, key=lambda i: (counts[i], i))
                self._anchored.setdefault(anchor, []).append(a.index)
            else:
                self._unanchored.append(a.index)
        self._applicable_cache: dict[int, tuple[int, ...]] = {}

    def step(self, state: int, action: int, rng=None) -> Step:
        """``rng`` is accepted for the generative-model protocol; this model is deterministic."""
        if state & self._pre[action] == self._pre[action] and not state & self._pre_neg[action]:
            nxt = (state & self._keep[action]) | self._add[action]
            return Step(nxt, (nxt & self._obs[action]) << 1, STEP_REWARD)
        return Step(state, FAILED, STEP_REWARD)

    def is_applicable(self, state: int, action: int) -> bool:
        return state & self._pre[action] == self._pre[action] and not state & self._pre_neg[action]

    def is_goal(self, state: int) -> bool:
        return state & self._goal_pos == self._goal_pos and not state & self._goal_neg

    def applicable_actions(self, state: int) -> tuple[int, ...]:
        """Applicable action indices in increasing (stable) order; cached per state."""
        cached = self._applicable_cache.get(state)
        if cached is not None:
            return cached
        found = [a for a in self._unanchored if self.is_applicable(state, a)]
        rest = state
        while rest:
            low = rest & -rest
            for a in self._anchored.get(low.bit_length() - 1, ()):
                if self.is_applicable(state, a):
                    found.append(a)
            rest ^= low
        result = tuple(sorted(found))
        if len(self._applicable_cache) > 200_000:
            self._applicable_cache.clear()
        self._applicable_cache[state] = result
        return result

    def run_plan(self, state: int, plan: list[int]) -> tuple[int, bool]:
        """Apply a plan; returns (final state, whether every step was applicable)."""
        ok = True
        for a in plan:
            step = self.step(state, a)
            ok = ok and step.observation != FAILED
            state = step.state
        return state, ok

    # ---- observations as people and messages see them -----------------------------------

    def observation_facts(self, observation: int) -> list[str]:
        return self.problem.task.atoms_of(observation >> 1)

    def describe_observation(self, observation: int) -> str:
        if observation == FAILED:
            return "failed"
        facts = self.observation_facts(observation)
        return "{" + ", ".join(facts) + "}" if facts else "{}"

    def encode_observation(self, failed: bool, facts: list[str]) -> int:
        if failed:
            return FAILED
        return self.problem.task.state_of(facts) << 1
