"""Plans cached by determinized state, suffixes included.

A plan from state s passes through states s_1, s_2, ...; its suffix from s_k is a plan from s_k
(the same actions reach the same goal in a deterministic model), so one planner call answers
every later request for a state on its way. POrTAL asks for exactly those: after inserting the
plan of particle s it often plans again for s at a deeper, meaningful node. Insertion keeps the
first plan stored for a state, so an answer never changes once given.
"""

from __future__ import annotations

from collections import OrderedDict

from portal_service.model.simulator import Simulator
from portal_service.planning.result import SearchResult, PlanStatus


class PlanCache:
    def __init__(self, simulator: Simulator, max_size: int = 200_000):
        self.sim = simulator
        self.max_size = max_size
        self._entries: OrderedDict[int, SearchResult] = OrderedDict()
        self.hits = 0
        self.misses = 0

    def __len__(self) -> int:
        return len(self._entries)

    def clear(self) -> None:
        self._entries.clear()

    def get(self, state: int) -> SearchResult | None:
        hit = self._entries.get(state)
        if hit is None:
            self.misses += 1
            return None
        self._entries.move_to_end(state)
        self.hits += 1
        return SearchResult(hit.status, hit.plan, 0.0, True, "cache", hit.detail, hit.cost)

    def put(self, state: int, result: SearchResult) -> None:
        """Store a definite answer (a plan, or no plan exists); a plan's suffixes too."""
        if result.status not in (PlanStatus.PLAN, PlanStatus.UNSOLVABLE):
            return
        if result.status is PlanStatus.PLAN:
            # Costs from the model, whoever made the result (a worker's message may carry none).
            cost = self.sim.plan_cost(result.plan)
            result = SearchResult(result.status, result.plan, result.search_time, result.cached, result.path,
                                result.detail, cost)
        self._store(state, result)
        if result.status is PlanStatus.PLAN:
            for k, action in enumerate(result.plan[:-1]):
                state = self.sim.step(state, action).state
                cost -= self.sim.cost(action)
                self._store(state, SearchResult(PlanStatus.PLAN, result.plan[k + 1:], 0.0, False, result.path,
                                              cost=cost))

    def _store(self, state: int, result: SearchResult) -> None:
        if state in self._entries:
            return
        self._entries[state] = result
        if len(self._entries) > self.max_size:
            self._entries.popitem(last=False)
