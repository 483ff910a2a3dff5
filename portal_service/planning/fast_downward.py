"""Fast Downward, wrapped once: one planner per problem, one entry point, :meth:`FastDownward.plan`.

A planning job is cheap because the task is translated to SAS+ once per problem
(:class:`~portal_service.planning.determinize.SasTemplate`); each job swaps in the particle's
initial state and runs only the compiled search (:mod:`.fast_path`), with a time and memory
limit (:mod:`.planner_process`). Plans are cached by determinized state. When the fast path
cannot serve (the state does not fit the template, or its plan does not check out in the
simulator), the job falls back to the full driver on a written PDDL problem
(:mod:`.driver_fallback`). Which search runs is data (:mod:`.search_configs`); what the
planner's exit code means, a named contract (:mod:`.exit_codes`).

"No plan exists" is a :class:`PlanStatus`, not an exception.
"""

from __future__ import annotations

import logging
import weakref

from portal_service.defaults import PLANNER_TIME_LIMIT
from portal_service.errors import PlannerError
from portal_service.model.grounding import normal_action_name
from portal_service.model.problem import Problem
from portal_service.model.simulator import Simulator
from portal_service.planning.determinize import FastPathUnavailable, SasTemplate, pddl_problem_text
from portal_service.planning.downward_install import SEARCH_BINARY, planner_available
from portal_service.planning.driver_fallback import search_with_driver
from portal_service.planning.fast_path import SearchProcess, end_all, search_fast
from portal_service.planning.plan_cache import PlanCache
from portal_service.planning.planner_process import Ended, wait_for_exit
from portal_service.planning.result import PlanStatus, SearchResult
from portal_service.planning.search_configs import CONFIGS, DEFAULT_CONFIG, SEARCHES, task_features

# Re-exported for callers that know only this module.
__all__ = ["FastDownward", "PlanStatus", "SearchResult", "CONFIGS", "DEFAULT_CONFIG", "SEARCHES",
           "SEARCH_BINARY", "planner_available", "wait_for_exit"]

log = logging.getLogger(__name__)


class FastDownward:
    """Plans for determinized particles of one problem. Not thread-safe: one per thread/process."""

    def __init__(self, problem: Problem, config: str = DEFAULT_CONFIG, time_limit: float = PLANNER_TIME_LIMIT,
                 memory_limit_mb: int = 2048, cache_size: int = 200_000, fast_path: bool = True,
                 standby: bool = True):
        if config not in CONFIGS:
            raise ValueError(f"unknown planner configuration {config!r} (choose from {', '.join(CONFIGS)})")
        if not SEARCH_BINARY.is_file():
            raise PlannerError(f"Fast Downward search binary not found at {SEARCH_BINARY}")
        self.problem = problem
        self.sim = Simulator(problem)
        self.config = config
        self.time_limit = time_limit
        self.memory_limit_mb = memory_limit_mb
        self.fast_path = fast_path
        self.standby = standby
        # The search process started for the next fast job (see .fast_path); a list, so the
        # finalizer that ends it holds no reference to the planner.
        self._next: list[SearchProcess] = []
        weakref.finalize(self, end_all, self._next)
        self._template: SasTemplate | None = None
        self._search_args: tuple[str, ...] | None = None
        self.cache = PlanCache(self.sim, cache_size)
        self.stats = {"calls": 0, "cache_hits": 0, "fast": 0, "driver": 0, "fallbacks": 0,
                      "search_seconds": 0.0}

    @property
    def template(self) -> SasTemplate:
        if self._template is None:
            self._template = SasTemplate(self.problem)
        return self._template

    @property
    def features(self) -> str:
        """What of the translated task decides the search: "axioms", "conditional effects" or "strips"."""
        return task_features(self.template)

    @property
    def search_args(self) -> tuple[str, ...]:
        """The search configuration chosen for this task (see SEARCHES)."""
        if self._search_args is None:
            self._search_args = SEARCHES[self.config, self.features]
            log.info("planner %s for a task with %s: %s", self.config, self.features, self._search_args[-1])
        return self._search_args

    @property
    def chosen_config(self) -> str:
        """One line for people: which search, and why."""
        return f"{self.config}: {self.search_args[-1]} (task with {self.features})"

    # ---- the one entry point ------------------------------------------------------------

    def plan(self, state: int) -> SearchResult:
        """A plan from ``state`` to the goal (cached by state, with the suffixes of every plan)."""
        self.stats["calls"] += 1
        hit = self.cache.get(state)
        if hit is not None:
            self.stats["cache_hits"] += 1
            return hit
        if self.sim.is_goal(state):
            result = SearchResult(PlanStatus.PLAN, (), 0.0, False, "fast", cost=0)
        else:
            result = None
            if self.fast_path:
                try:
                    result = self.plan_fast(state)
                except FastPathUnavailable as exc:
                    log.debug("fast path unavailable: %s", exc)
                if result is not None and result.status is PlanStatus.PLAN and not self._valid(state, result.plan):
                    log.warning("fast-path plan does not reach the goal in the simulator; using the driver")
                    result = None
                if result is None:
                    self.stats["fallbacks"] += 1
            if result is None:
                result = self.plan_driver(state)
        self.cache.put(state, result)
        return result

    def _valid(self, state: int, plan: tuple[int, ...]) -> bool:
        final, ok = self.sim.run_plan(state, list(plan))
        return ok and self.sim.is_goal(final)

    # ---- the two ways of searching ------------------------------------------------------

    def plan_fast(self, state: int) -> SearchResult:
        """Search only, on the translated task with ``state`` swapped in (:mod:`.fast_path`)."""
        sas = self.template.sas_text(state).encode()
        result = self._searched(search_fast(self._next, sas, self._start_search, self.time_limit), "fast")
        if self.standby:
            self._next.append(self._start_search())
        self.stats["fast"] += 1
        return result

    def _start_search(self) -> SearchProcess:
        return SearchProcess([str(SEARCH_BINARY), *self.search_args], self.memory_limit_mb)

    def close(self) -> None:
        """End the search process kept waiting for the next job (also done when collected)."""
        end_all(self._next)

    def plan_driver(self, state: int) -> SearchResult:
        """Translate and search from a written PDDL problem (:mod:`.driver_fallback`)."""
        ended = search_with_driver(self.problem.files.domain, pddl_problem_text(self.problem, state),
                                   self.search_args, self.time_limit, self.memory_limit_mb)
        result = self._searched(ended, "driver")
        self.stats["driver"] += 1
        return result

    def _searched(self, ended: Ended, path: str) -> SearchResult:
        """The result of one search: its plan parsed, and the plan's cost from the model."""
        self.stats["search_seconds"] += ended.seconds
        if ended.status is not PlanStatus.PLAN:
            return SearchResult(ended.status, (), ended.seconds, False, path, ended.detail)
        plan = self.parse_plan(ended.plan_text)
        return SearchResult(PlanStatus.PLAN, plan, ended.seconds, False, path, cost=self.sim.plan_cost(plan))

    def parse_plan(self, text: str) -> tuple[int, ...]:
        index = self.problem.task.action_index
        plan = []
        for line in text.splitlines():
            line = line.strip().lower()
            if not line or line.startswith(";"):
                continue
            line = normal_action_name(line)
            if line not in index:
                raise PlannerError(f"plan names an unknown action {line!r}")
            plan.append(index[line])
        return tuple(plan)

    def action_names(self, plan: tuple[int, ...]) -> list[str]:
        return [self.problem.task.actions[a].name for a in plan]
