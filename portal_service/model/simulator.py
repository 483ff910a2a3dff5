"""The deterministic core of the generative model: ``step(s, a) -> (s', o, r)`` without noise,
shared by every solver, the limit and the robot; states are int bitsets.

After action ``a`` in state ``s``: if ``a`` is applicable, the next state is ``s'`` =
apply(a, s) and the observation is the set of atoms that ``a``'s ``[[observe]]`` rules reveal
*and that hold in* ``s'`` (so a ``sense`` in an empty cell observes "none of them"); if it is
not (the robot acted on a wrong belief), it fails: the state does not change and the observation
is ``FAILED``. Either way the reward is minus the action's cost (1 where the domain has no action
costs). What a noisy sensor or a slipping grasp adds to this, and every likelihood, is the
observation model's (:mod:`portal_service.model.observation`), which steps through this one.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from portal_service.model.observation import FAILED, Step
from portal_service.model.problem import Problem

STEP_REWARD = -1.0  # the reward of a unit-cost action


def _bits(mask: int) -> tuple[int, ...]:
    out = []
    while mask:
        low = mask & -mask
        out.append(low.bit_length() - 1)
        mask ^= low
    return tuple(out)


class Simulator:
    """Deterministic simulator over a grounded :class:`Problem`; states are int bitsets."""

    def __init__(self, problem: Problem):
        self.problem = problem
        task = problem.task
        self.actions = task.actions
        self.task = task
        # An action that four masks do not say (conditional effects, alternative preconditions,
        # or any action where derived atoms must be recomputed) is "general": its plain
        # precondition is -1, which no state meets, so the plain path below stays as fast as it
        # was and such an action falls through to ``_general``.
        self._general = tuple(None if a.plain and not task.axiom_strata else a for a in task.actions)
        self._pre = tuple(a.pre if g is None else -1 for a, g in zip(task.actions, self._general))
        self._pre_neg = tuple(a.pre_neg for a in task.actions)
        self._keep = tuple(~a.delete for a in task.actions)
        self._add = tuple(a.add for a in task.actions)
        self._reward = tuple(-float(a.cost) for a in task.actions)
        self.costs = tuple(a.cost for a in task.actions)
        self._obs = problem.observation_masks
        self._goal_pos, self._goal_neg = task.goal_pos, task.goal_neg
        # Successor generator: each action hangs under one of its precondition atoms (the one
        # shared by the fewest actions), so only actions under a true atom are checked.
        # An action with alternative preconditions hangs under none.
        counts = [0] * task.n_atoms
        for a in task.actions:
            for i in range(task.n_atoms):
                if a.pre >> i & 1:
                    counts[i] += 1
        self._anchored: dict[int, list[int]] = {}
        self._unanchored: list[int] = []
        for a in task.actions:
            atoms = [i for i in range(task.n_atoms) if a.pre >> i & 1] if not a.alternatives else []
            if atoms:
                anchor = min(atoms, key=lambda i: (counts[i], i))
                self._anchored.setdefault(anchor, []).append(a.index)
            else:
                self._unanchored.append(a.index)
        self._applicable_cache: dict[int, tuple[int, ...]] = {}
        self._atom_lists: dict[int, tuple] = {}  # action -> its atoms, for step_slices

    def step(self, state: int, action: int) -> Step:
        """The action's effect and its noise-free observation (the observation model adds the
        noise, :mod:`portal_service.model.observation`)."""
        if state & self._pre[action] == self._pre[action] and not state & self._pre_neg[action]:
            nxt = (state & self._keep[action]) | self._add[action]
            return Step(nxt, (nxt & self._obs[action]) << 1, self._reward[action])
        general = self._general[action]
        if general is not None and general.applicable(state):
            nxt = self.task.successor(state, general)
            return Step(nxt, (nxt & self._obs[action]) << 1, self._reward[action])
        return Step(state, FAILED, self._reward[action])

    @property
    def general_actions(self) -> tuple[int, ...]:
        """The actions that go the general path (not four masks), in index order."""
        return tuple(i for i, g in enumerate(self._general) if g is not None)

    def cost(self, action: int) -> int:
        """What ``action`` costs, applicable or not (its reward is minus this)."""
        return self.costs[action]

    def plan_cost(self, plan: Sequence[int]) -> int:
        """The sum of a plan's action costs (its length in a domain without costs)."""
        costs = self.costs
        return sum(costs[a] for a in plan)

    # ---- many particles under one action --------------------------------------------------
    #
    # POrTAL's Rollout simulates every particle of a node under the plan's next action. Three
    # ways, all giving what ``step`` gives particle by particle (tests check it):
    #
    # - ``step`` in a loop: the reference;
    # - ``step_all``: the same loop over ints in one call, without a Step per particle: what a
    #   caller whose particles are ints (a belief) uses;
    # - ``step_slices``: the particles bit-sliced (column i is an int whose bit p says particle p
    #   holds atom i), so one big-int operation per atom the action reads or writes steps every
    #   particle at once. Slicing and unslicing cost about as much as a loop step per particle,
    #   so it pays when the slices are kept over several steps (bench/rollout.py).

    def step_all(self, states: Sequence[int], action: int) -> tuple[list[int], list[int]]:
        """Every state under ``action``: (next states, observations), in order, as ``step`` gives them."""
        pre, neg, keep, add, obs = (self._pre[action], self._pre_neg[action], self._keep[action],
                                    self._add[action], self._obs[action])
        nxt: list[int] = []
        out: list[int] = []
        general = self._general[action]
        if general is not None:
            successor = self.task.successor
            for state in states:
                if general.applicable(state):
                    following = successor(state, general)
                    nxt.append(following)
                    out.append((following & obs) << 1)
                else:
                    nxt.append(state)
                    out.append(FAILED)
            return nxt, out
        for state in states:
            if state & pre == pre and not state & neg:
                following = (state & keep) | add
                nxt.append(following)
                out.append((following & obs) << 1)
            else:
                nxt.append(state)
                out.append(FAILED)
        return nxt, out

    def slices(self, states: Sequence[int]) -> list[int]:
        """The states bit-sliced: one int per atom, bit p for ``states[p]``."""
        n, size = len(states), (self.problem.task.n_atoms + 7) // 8
        if not n:
            return [0] * self.problem.task.n_atoms
        rows = np.frombuffer(b"".join(s.to_bytes(size, "little") for s in states), dtype=np.uint8)
        bits = np.unpackbits(rows.reshape(n, size), axis=1, bitorder="little")[:, :self.problem.task.n_atoms]
        # packbits on a transposed view is several times slower than on a contiguous copy
        data = np.packbits(np.ascontiguousarray(bits.T), axis=1, bitorder="little").tobytes()
        width = (n + 7) // 8
        return [int.from_bytes(data[i:i + width], "little") for i in range(0, len(data), width)]

    def unslice(self, columns: Sequence[int], n: int, members: int | None = None) -> list[int]:
        """The states of bit-sliced ``columns`` (``n`` particles), in order; only ``members`` (a mask) if given."""
        atoms, width = len(columns), (n + 7) // 8
        data = np.frombuffer(b"".join(c.to_bytes(width, "little") for c in columns), dtype=np.uint8)
        bits = np.unpackbits(data.reshape(atoms, width), axis=1, bitorder="little", count=n).T
        if members is not None:
            keep = np.unpackbits(np.frombuffer(members.to_bytes(width, "little"), dtype=np.uint8),
                                 bitorder="little", count=n)
            bits = bits[keep.astype(bool)]
        rows = np.packbits(np.ascontiguousarray(bits), axis=1, bitorder="little").tobytes()
        size = (atoms + 7) // 8
        return [int.from_bytes(rows[i:i + size], "little") for i in range(0, len(rows), size)]

    def _atoms_of(self, action: int) -> tuple:
        lists = self._atom_lists.get(action)
        if lists is None:
            act = self.actions[action]
            lists = (_bits(act.pre), _bits(act.pre_neg), _bits(act.delete & ~act.add), _bits(act.add),
                     _bits(self._obs[action]))
            self._atom_lists[action] = lists
        return lists

    def step_slices(self, columns: Sequence[int], active: int, action: int) -> tuple[list[int], dict[int, int]]:
        """``step`` for every particle of ``active`` (a mask over the slices' bits) at once.

        Returns the next slices (particles outside ``active`` are carried along unchanged) and
        the observations: observation -> mask of the particles that see it. A particle's next
        state is its bit in the next slices; its observation, the key whose mask holds its bit.
        """
        if self._general[action] is not None:
            ok, nxt = self._general_slices(columns, active, action)
            reveal = self._atoms_of(action)[4]
        else:
            pre, neg, delete, add, reveal = self._atoms_of(action)
            ok = active
            for i in pre:
                ok &= columns[i]
            for i in neg:
                ok &= ~columns[i]
            nxt = list(columns)
            for i in delete:
                nxt[i] &= ~ok
            for i in add:
                nxt[i] |= ok
        groups = {0: ok} if ok else {}
        for i in reveal:  # split each group by whether its particles hold the revealed atom
            split: dict[int, int] = {}
            for seen, mask in groups.items():
                holds, lacks = mask & nxt[i], mask & ~nxt[i]
                if holds:
                    split[seen | 1 << i] = holds
                if lacks:
                    split[seen] = lacks
            groups = split
        observations = {seen << 1: mask for seen, mask in groups.items()}
        if active & ~ok:
            observations[FAILED] = active & ~ok
        return nxt, observations

    @staticmethod
    def _holds(columns: Sequence[int], mask: int, pos: int, neg: int) -> int:
        """The particles of ``mask`` where every atom of ``pos`` holds and none of ``neg``."""
        while pos and mask:
            low = pos & -pos
            mask &= columns[low.bit_length() - 1]
            pos ^= low
        while neg and mask:
            low = neg & -neg
            mask &= ~columns[low.bit_length() - 1]
            neg ^= low
        return mask

    def _general_slices(self, columns: Sequence[int], active: int, action: int) -> tuple[int, list[int]]:
        """``step_slices`` of a general action: (particles it applies to, next slices).

        Each variant takes the particles its precondition admits and no earlier variant took;
        each conditional effect fires on the particles its condition admits in the slices
        *before* the action; add wins over delete; then the derived atoms of the moved particles
        are recomputed stratum by stratum, one big-int operation per axiom and round.
        """
        holds = self._holds
        ok = 0
        adds: dict[int, int] = {}
        deletes: dict[int, int] = {}
        for v in self.actions[action].variants():
            mine = holds(columns, active & ~ok, v.pre, v.pre_neg)
            if not mine:
                continue
            ok |= mine
            firing = [(mine, v.add, v.delete)]
            for e in v.effects:
                fired = holds(columns, mine, e.cond, e.cond_neg)
                if fired:
                    firing.append((fired, e.add, e.delete))
            for who, add, delete in firing:
                for i in _bits(add):
                    adds[i] = adds.get(i, 0) | who
                for i in _bits(delete):
                    deletes[i] = deletes.get(i, 0) | who
        nxt = list(columns)
        for i, who in deletes.items():
            nxt[i] &= ~(who & ~adds.get(i, 0))
        for i, who in adds.items():
            nxt[i] |= who
        if ok and self.task.axiom_strata:
            for i in _bits(self.task.derived_mask):
                nxt[i] &= ~ok
            for stratum in self.task.axiom_strata:
                changed = True
                while changed:
                    changed = False
                    for ax in stratum:
                        head = ax.head.bit_length() - 1
                        new = holds(nxt, ok & ~nxt[head], ax.cond, ax.cond_neg)
                        if new:
                            nxt[head] |= new
                            changed = True
        return ok, nxt

    def is_applicable(self, state: int, action: int) -> bool:
        general = self._general[action]
        if general is not None:
            return general.applicable(state)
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

    def successors(self, state: int) -> list[tuple[int, int]]:
        """(action, next state) for each action applicable in ``state``, in index order: what
        ``applicable_actions`` and ``step`` give, in one pass and uncached. A state-space
        enumeration asks this once per state, where the cache would only fill up and the second
        applicability check of ``step`` would be spent again."""
        anchored = self._anchored
        candidates = list(self._unanchored)
        rest = state
        while rest:
            low = rest & -rest
            under = anchored.get(low.bit_length() - 1)
            if under:
                candidates.extend(under)
            rest ^= low
        candidates.sort()
        pre, neg, keep, add, general = self._pre, self._pre_neg, self._keep, self._add, self._general
        out = []
        for a in candidates:
            g = general[a]
            if g is None:
                p = pre[a]
                if state & p == p and not state & neg[a]:
                    out.append((a, (state & keep[a]) | add[a]))
            elif g.applicable(state):
                out.append((a, self.task.successor(state, g)))
        return out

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
