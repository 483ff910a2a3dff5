"""The interval ``portal bounds`` reports: which searches run, within which limits, which closed.

Two exact methods close different problems: the A* search per level (:mod:`.exact`) is fast
where the clairvoyant bound is close and a level's states are few (office, elevator), the value
iteration over the reachable belief graph (:mod:`.beliefspace`) where the bound is weak and
knowledge flags make many states per level but the beliefs themselves are few (doors, unix).
``method="auto"`` runs both at once, each in a process of its own with the whole limit: the
first to close gives the optimum and the other is stopped; if neither closes, the better end of
each gives the interval. ``"exact"`` or ``"beliefs"`` runs one alone.

Before any search: the distances (their sources bounded by the same deadline; where there is no
SAS+ table, over the atoms something reads, :mod:`.relevance`) and the clairvoyant bound, handed
to ``on_clairvoyant`` as soon as it is had. Under a noisy observation model the searches are
:mod:`.noisy`'s instead.
"""

from __future__ import annotations

import ctypes
import logging
import math
import multiprocessing
import multiprocessing.connection
import os
import signal
import time
from dataclasses import dataclass, field

from portal_service.limit.beliefspace import belief_space_optimum
from portal_service.limit.exact import (ExactSearch, LimitResult, distance_figures, make_distances,
                                        weighted_clairvoyant)
from portal_service.limit.policy import PolicyTree, complete_policy
from portal_service.limit.statespace import DEFAULT_MAX_STATES
from portal_service.limit.stopping import LimitReached
from portal_service.limit.tabular import DEFAULT_MAX_CELLS
from portal_service.model.problem import Problem
from portal_service.model.simulator import Simulator

log = logging.getLogger(__name__)
INFINITY = math.inf

METHODS = ("auto", "exact", "beliefs")
METHOD_NAMES = {"exact": "the exact search", "beliefs": "the belief-space value iteration"}
# Seconds a search process may take past its completion's deadline before it is killed.
KILL_MARGIN = 5.0


@dataclass
class Run:
    """What one search gave, in expected cost from the start."""

    method: str
    solved: bool
    lower: float
    upper: float
    stopped_by: str | None
    expansions: int
    beliefs: int  # beliefs solved (exact search) or in the graph (value iteration)
    seconds: float
    distances: dict
    policy: PolicyTree | None = field(repr=False, default=None)
    error: str | None = None

    @property
    def name(self) -> str:
        return METHOD_NAMES.get(self.method, self.method)


def _fresh_search(problem: Problem, dist, max_nodes: int, memory_limit: float, deadline: float) -> ExactSearch:
    search = ExactSearch(problem, dist, max_nodes, 0.0, memory_limit)
    search.deadline = deadline
    return search


def run_exact(search: ExactSearch, problem: Problem, completion_deadline: float | None) -> Run:
    """The A* search per level from the root, then its policy completed by the rules."""
    started = time.perf_counter()
    value, stopped = search.solve_root()
    lower, upper, tree = search.completed(problem, value, stopped, completion_deadline)
    return Run("exact", stopped is None, lower, upper, stopped, search.expansions, len(search.exact),
               time.perf_counter() - started, distance_figures(search.dist), tree)


def run_beliefs(search: ExactSearch, problem: Problem, completion_deadline: float | None) -> Run:
    """The rules' policy (its value prunes the graph), then the belief-space value iteration."""
    started = time.perf_counter()
    total = sum(search.prior)
    try:
        first = complete_policy(problem, search.sim, search.dist, {}, search.prior, search.cost, search.scale,
                                search.deadline)
    except LimitReached:
        first = None
    stopped, lower, upper, tree, space = belief_space_optimum(search, problem, search.sim, first,
                                                              completion_deadline)
    solved = stopped is None
    if solved and tree is not None and tree.value > lower:
        log.warning("the value iteration closed at %s but its policy is worth %s", lower / total, tree.value / total)
    return Run("beliefs", solved, lower / total, (lower if solved else upper) / total, stopped, space.expansions,
               len(space.nodes), time.perf_counter() - started, distance_figures(search.dist), tree)


RUNNERS = {"exact": run_exact, "beliefs": run_beliefs}


PR_SET_PDEATHSIG = 1  # prctl(2): the signal the kernel sends a process when its parent dies


def _die_with(parent: int) -> None:
    """The kernel kills this process when ``parent`` dies (Linux; elsewhere only the alarm ends
    it). A search must not outlive ``portal bounds`` killed by its user: it would run out its
    time limit holding the command's output pipes, and whoever reads them waits as long."""
    try:
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
    except (OSError, AttributeError):
        return
    if os.getppid() != parent:  # it died before the request was made
        os._exit(1)


def _child(conn, parent: int, method: str, problem: Problem, dist, max_nodes: int, memory_limit: float,
           deadline: float, completion_deadline: float) -> None:
    os.setsid()  # its own process group: killing it ends its Fast Downward searches too
    _die_with(parent)
    signal.alarm(int(math.ceil(completion_deadline - time.perf_counter() + KILL_MARGIN)) + 1)
    try:
        search = _fresh_search(problem, dist, max_nodes, memory_limit, deadline)
        conn.send(RUNNERS[method](search, problem, completion_deadline))
    except Exception as exc:  # reported to the parent, which uses the other search's interval
        conn.send(Run(method, False, 0.0, INFINITY, None, 0, 0, 0.0, {}, None, f"{type(exc).__name__}: {exc}"))
    finally:
        conn.close()


def run_both(problem: Problem, dist, max_nodes: int, memory_limit: float, deadline: float,
             completion_deadline: float) -> list[Run]:
    """Both searches at once, one process each; the first that closes ends the other."""
    dist.close()  # the children must not share the parent's waiting planner processes
    ctx = multiprocessing.get_context("fork")
    children = {}
    for method in RUNNERS:
        here, there = ctx.Pipe(duplex=False)
        child = ctx.Process(target=_child, args=(there, os.getpid(), method, problem, dist, max_nodes, memory_limit,
                                                 deadline, completion_deadline))
        child.start()
        there.close()
        children[here] = (method, child)
    runs: list[Run] = []
    try:
        waiting = dict(children)
        while waiting:
            left = completion_deadline + KILL_MARGIN - time.perf_counter()
            ready = multiprocessing.connection.wait(list(waiting), timeout=max(0.0, left))
            if not ready:
                break
            for conn in ready:
                method, _child_process = waiting.pop(conn)
                try:
                    run = conn.recv()
                except EOFError:
                    run = Run(method, False, 0.0, INFINITY, None, 0, 0, 0.0, {}, None, "the search process died")
                if run.error:
                    log.warning("%s failed: %s", METHOD_NAMES[method], run.error)
                runs.append(run)
                if run.solved:
                    waiting = {}
                    break
    finally:
        for conn, (method, child) in children.items():
            if child.is_alive():
                try:
                    os.killpg(child.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
            child.join(5)
            conn.close()
    return runs


def bounds(problem: Problem, method: str = "auto", time_limit: float = 120.0, max_nodes: int = 10_000_000,
           memory_limit: float = 4096.0, max_states: int = DEFAULT_MAX_STATES, max_cells: int = DEFAULT_MAX_CELLS,
           on_clairvoyant=None, completion_grace: float = 2.0) -> LimitResult:
    """The clairvoyant bound, then the optimum or an interval around it (see the module
    docstring); everything but the policy completion within ``time_limit``, the completion
    within ``completion_grace`` seconds more."""
    if method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(METHODS)}, not {method!r}")
    started = time.perf_counter()
    deadline = started + time_limit
    completion_deadline = deadline + completion_grace
    sim = Simulator(problem)
    try:
        dist = make_distances(problem, sim, None, max_states, max_cells, deadline=deadline, relevant_only=True)
    except LimitReached:
        if on_clairvoyant is not None:
            on_clairvoyant(0.0, 0)
        return LimitResult(False, 0.0, INFINITY, 0.0, "time", 0, 0, time.perf_counter() - started,
                           {"method": "none"}, None, clairvoyant_worlds=0, method="none")
    search = _fresh_search(problem, dist, max_nodes, memory_limit, deadline)
    total = sum(search.prior)
    clairvoyant, worlds_done = weighted_clairvoyant(search, deadline)
    clairvoyant /= total
    if on_clairvoyant is not None:
        on_clairvoyant(clairvoyant, worlds_done)
    if worlds_done < len(search.root):
        search.dist.deadline = completion_deadline
        try:
            tree = complete_policy(problem, search.sim, dist, {}, search.prior, search.cost, search.scale,
                                   completion_deadline)
        except LimitReached:
            tree = None
        runs = [Run("exact", False, clairvoyant, tree.value / total if tree else INFINITY, "time", 0, 0,
                    time.perf_counter() - started, distance_figures(dist), tree)]
    elif method == "auto":
        runs = run_both(problem, dist, max_nodes, memory_limit, deadline, completion_deadline)
    else:
        runs = [RUNNERS[method](search, problem, completion_deadline)]
    return combine(runs, clairvoyant, worlds_done, time.perf_counter() - started)


def combine(runs: list[Run], clairvoyant: float, worlds_done: int, seconds: float) -> LimitResult:
    """One result from the runs: a closed run's value, else the largest lower end (never below
    the clairvoyant bound) and the least upper end with its policy."""
    good = [r for r in runs if r.error is None] or runs
    solved = [r for r in good if r.solved]
    if solved:
        best = min(solved, key=lambda r: r.seconds)
        return LimitResult(True, best.lower, best.upper, clairvoyant, None, best.expansions, best.beliefs, seconds,
                           best.distances, best.policy, clairvoyant_worlds=worlds_done, method=best.method,
                           runs=runs)
    lower = max([clairvoyant] + [r.lower for r in good])
    upper_run = min(good, key=lambda r: r.upper) if good else None
    stopped = next((r.stopped_by for r in good if r.stopped_by), "time")
    return LimitResult(False, lower, upper_run.upper if upper_run else INFINITY, clairvoyant, stopped,
                       sum(r.expansions for r in good), sum(r.beliefs for r in good), seconds,
                       upper_run.distances if upper_run else {"method": "none"},
                       upper_run.policy if upper_run else None, clairvoyant_worlds=worlds_done,
                       method=upper_run.method if upper_run else "none", runs=runs)
