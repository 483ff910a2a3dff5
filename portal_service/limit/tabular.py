"""d*(s) for every state at once: a table over the SAS+ variables of one world's translation.

Fast Downward's translator, run on one world's initial state (the candidate facts of that world
added to ``:init``, nothing forced fluent), finds the task's mutex groups: in the office domain
the robot's cell, each item's place (a table, the hand, the box) and the flags, six variables
whose product is a few million cells. The ground actions of the simulator (not the
translator's operators: the semantics stay the simulator's) are then written as slices of that
table, and backward value iteration (each sweep applies every action in place, Gauss-Seidel,
until nothing changes) gives d* of every cell, for every world, since the worlds differ only in
the initial state.

Where the grouping does not describe the simulator exactly this module declines
(:class:`TableUnavailable`) and the caller uses another method: an atom that some precondition
or the goal reads is in no group (the translator found it static in that world, as the hidden
facts of the elevator domain are), an action writes two values of one group or deletes one
without a "none" value, a world's initial state is not one value per group, the table is larger
than ``max_cells``, or the task has action costs beyond ints or conditional effects the ground
actions do not express as masks.

``costs`` replaces the actions' costs (slip-adjusted ones, floats: then the table holds floats);
``deadline`` (a ``time.perf_counter`` value) is checked after each sweep, and past it the table
is abandoned with :class:`~portal_service.limit.stopping.LimitReached`.
"""

from __future__ import annotations

import itertools
import math

import numpy as np

from portal_service.limit.statespace import action_costs
from portal_service.limit.stopping import check_deadline
from portal_service.model.grounding import load_fd_task, parse_atom
from portal_service.model.problem import Problem
from portal_service.model.simulator import Simulator

DEFAULT_MAX_CELLS = 40_000_000
UNREACHED = np.iinfo(np.int32).max // 2
UNREACHED_SMALL = np.iinfo(np.int16).max // 2


class TableUnavailable(Exception):
    """The state space cannot be tabulated over the translator's variables (says why)."""


def _sas_atom(value_name: str):
    """'Atom at(cup, t1)' -> (True, '(at cup t1)'); 'NegatedAtom ...' -> (False, ...); else None."""
    for prefix, positive in (("Atom ", True), ("NegatedAtom ", False)):
        if value_name.startswith(prefix):
            pred, _, rest = value_name[len(prefix):].partition("(")
            args = [a.strip() for a in rest.rstrip(")").split(",") if a.strip()]
            return positive, "(" + " ".join([pred, *args]) + ")"
    return None


def _groups(problem: Problem) -> list[tuple[list[tuple[int, int]], int | None, int]]:
    """Per SAS+ variable: ([(atom bit, value)], the value meaning 'none of them' or None, size)."""
    from fast_downward.translate import pddl

    from portal_service.planning.determinize import translate_quietly

    files = problem.files
    task = load_fd_task(files.domain, files.problem)
    present = {(a.predicate, tuple(a.args)) for a in task.init if isinstance(a, pddl.Atom)}
    for fact in problem.world_facts(0):
        pred, args = parse_atom(fact)
        if (pred, args) not in present:
            task.init.append(pddl.Atom(pred, list(args)))
    try:
        sas = translate_quietly(task, files.domain, files.problem)
    except Exception as exc:  # the translator signals trouble with assorted exception types
        raise TableUnavailable(f"translation failed: {type(exc).__name__}: {exc}") from exc
    index = problem.task.atom_index
    out = []
    for names in sas.variables.value_names:
        atoms, none = [], None
        for value, name in enumerate(names):
            parsed = _sas_atom(name)
            if parsed is None or not parsed[0]:
                none = value
                continue
            if parsed[1] not in index:
                raise TableUnavailable(f"SAS+ value {name!r} names no ground atom")
            atoms.append((index[parsed[1]], value))
        out.append((atoms, none, len(names)))
    return out


class TabularDistances:
    """d* of every state, tabulated; the interface of ``OptimalDistances`` (no planner calls)."""

    method = "table"

    def __init__(self, problem: Problem, simulator: Simulator | None = None, max_cells: int = DEFAULT_MAX_CELLS,
                 deadline: float | None = None, costs=None):
        self.problem = problem
        self.sim = simulator if simulator is not None else Simulator(problem)
        task = problem.task
        # Conditional effects, alternative preconditions and derived atoms are not four masks.
        general = [a.name for a in task.actions if not getattr(a, "plain", True)]
        if general or getattr(task, "axiom_strata", None):
            raise TableUnavailable(f"{general[0] if general else 'derived atoms'}: not four masks")
        groups = _groups(problem)
        self.shape = tuple(size for _atoms, _none, size in groups)
        cells = math.prod(self.shape)
        if cells > max_cells:
            raise TableUnavailable(f"{cells} cells, more than {max_cells}")
        self._var_of: dict[int, tuple[int, int]] = {}  # atom bit -> (variable, value)
        for v, (atoms, _none, _size) in enumerate(groups):
            for bit, value in atoms:
                self._var_of[bit] = (v, value)
        self._none = [none for _atoms, none, _size in groups]
        self._bits = [atoms for atoms, _none, _size in groups]
        read = task.goal_pos | task.goal_neg
        for a in task.actions:
            read |= a.pre | a.pre_neg
        unmapped = [task.atoms[i] for i in range(task.n_atoms) if read >> i & 1 and i not in self._var_of]
        if unmapped:
            raise TableUnavailable(f"{unmapped[0]} is read but in no SAS+ variable (static in the translated world)")
        # Per variable: the mask of its atoms, the value of each single atom, its 'none' value.
        self._lookup = [(sum(1 << bit for bit, _v in atoms), {1 << bit: value for bit, value in atoms}, none)
                        for atoms, none, _size in groups]
        self._memo: dict[int, int | float] = {}
        self.cost = action_costs(problem) if costs is None else list(costs)
        self._deadline = self.deadline = deadline
        self._ops = [op for a in task.actions for op in self._slices(a)]
        for _w, _p, s in problem.iter_worlds():
            self.index(s)  # raises if a world does not fit
        self.table = self._solve(self._goal_slices(task))
        self.searches = 1
        self.enumerated = cells
        self.lookups = 0
        self.planner_searches = 0

    # ---- building -------------------------------------------------------------------------

    def _conditions(self, pos: int, neg: int) -> list[dict[int, int]]:
        """The assignments (variable -> value) meaning 'every atom of pos, none of neg'."""
        fixed: dict[int, int] = {}
        for bit in _bits_of(pos):
            v, value = self._var_of[bit]
            if fixed.get(v, value) != value:
                return []
            fixed[v] = value
        choices: dict[int, list[int]] = {}
        for bit in _bits_of(neg):
            v, value = self._var_of[bit]
            if v in fixed:
                if fixed[v] == value:
                    return []
                continue
            allowed = choices.get(v, list(range(self.shape[v])))
            choices[v] = [x for x in allowed if x != value]
        out = []
        keys = sorted(choices)
        for combo in itertools.product(*(choices[k] for k in keys)):
            out.append({**fixed, **dict(zip(keys, combo))})
        return out

    def _slices(self, action):
        effects: dict[int, int] = {}
        for bit in _bits_of(action.add):
            if bit not in self._var_of:
                continue  # an atom nothing reads: the distance does not depend on it
            v, value = self._var_of[bit]
            if v in effects and effects[v] != value:
                raise TableUnavailable(f"{action.name} writes two values of one variable")
            effects[v] = value
        for bit in _bits_of(action.delete & ~action.add):
            if bit not in self._var_of:
                continue
            v, value = self._var_of[bit]
            if v in effects:
                continue
            if self._none[v] is None:
                raise TableUnavailable(f"{action.name} deletes a value with no 'none' to fall back on")
            effects[v] = ("del", value)
        conditions = self._conditions(action.pre, action.pre_neg)
        # A delete of an atom the precondition does not fix: a binary variable becomes 'none'
        # either way; a larger one only where it held that atom (so the condition is split).
        for v, e in list(effects.items()):
            if isinstance(e, tuple):
                if self.shape[v] == 2:
                    effects[v] = self._none[v]
                else:
                    conditions = [c if v in c else {**c, v: x} for c in conditions
                                  for x in (range(self.shape[v]) if v not in c else [None])]
        ops = []
        for pre in conditions:
            src, dst = [], []
            for v in range(len(self.shape)):
                p = pre.get(v)
                e = effects.get(v)
                if isinstance(e, tuple):  # a delete: only where the deleted value held
                    e = self._none[v] if p == e[1] else None
                src.append(slice(None) if p is None else slice(p, p + 1))
                dst.append(src[-1] if e is None else slice(e, e + 1))
            if src != dst:
                ops.append((tuple(src), tuple(dst), self.cost[action.index], action.index))
        return ops

    def _goal_slices(self, task):
        return [tuple(slice(None) if c.get(v) is None else slice(c[v], c[v] + 1) for v in range(len(self.shape)))
                for c in self._conditions(task.goal_pos, task.goal_neg)]

    def _solve(self, goals) -> np.ndarray:
        # int16 halves the memory traffic while the costs leave room above UNREACHED; values only
        # decrease, so an unchanged table says the sweep changed nothing (for ints, an unchanged
        # sum; for float costs, the table compared with the last sweep's).
        if all(float(c).is_integer() for c in self.cost):
            small = max(self.cost, default=1) < np.iinfo(np.int16).max - UNREACHED_SMALL
            unreached = UNREACHED_SMALL if small else UNREACHED
            dtype = np.int16 if small else np.int32
        else:
            unreached, dtype = float(UNREACHED), np.float64
        table = np.full(self.shape, unreached, dtype=dtype)
        for g in goals:
            table[g] = 0
        floats = dtype is np.float64
        total = table.copy() if floats else int(table.sum(dtype=np.int64))
        while True:
            for src, dst, cost, _a in self._ops:
                region = table[src]
                np.minimum(region, table[dst] + cost, out=region)
            check_deadline(self._deadline)
            now = table.copy() if floats else int(table.sum(dtype=np.int64))
            if (np.array_equal(now, total) if floats else now == total):
                self.unreached = unreached
                return table
            total = now

    # ---- queries --------------------------------------------------------------------------

    def index(self, state: int) -> tuple[int, ...]:
        out = []
        for mask, values, none in self._lookup:
            value = values.get(state & mask, none) if state & mask else none
            if value is None:
                raise TableUnavailable("a state holds two values, or none, of one SAS+ variable")
            out.append(value)
        return tuple(out)

    def known(self, state: int):
        """d*(state): every distance is known (the search's hot path, so no counting)."""
        d = self._memo.get(state)
        if d is None:
            d = self.table[self.index(state)].item()
            d = self._memo[state] = math.inf if d >= self.unreached else d
        return d

    def __call__(self, state: int):
        self.lookups += 1
        return self.known(state)

    def prefetch(self, states) -> None:
        pass

    def close(self) -> None:
        pass

    def plan(self, state: int) -> tuple[int, ...]:
        """A cheapest plan: from each state the first applicable action (in index order) that
        leads to a state exactly its cost closer."""
        sim, plan = self.sim, []
        d = self(state)
        if d == math.inf:
            from portal_service.errors import PlannerError

            raise PlannerError("no plan exists from this state")
        while not sim.is_goal(state):
            for a in sim.applicable_actions(state):
                nxt = sim.step(state, a).state
                if nxt != state and math.isclose(self(nxt) + self.cost[a], d, rel_tol=1e-12, abs_tol=1e-9):
                    plan.append(a)
                    state, d = nxt, d - self.cost[a]
                    break
            else:
                raise AssertionError("the table has no cheapest successor")
        return tuple(plan)


def _bits_of(mask: int):
    while mask:
        low = mask & -mask
        yield low.bit_length() - 1
        mask ^= low
