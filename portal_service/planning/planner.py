"""What a planner is to the layers above: a determinized search for one state (:class:`Planner`),
and one that takes several jobs at once (:class:`PipelinedPlanner`, a worker pool). Fast Downward
in-process (:class:`~portal_service.planning.fast_downward.FastDownward`) and the service's task
planner on the worker pool both are; the solvers and the limit only see these.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

from portal_service.planning.result import SearchResult


@runtime_checkable
class Planner(Protocol):
    """Determinize a particle and plan for it (Fast Downward in-process, or a worker pool)."""

    def plan(self, state: int) -> SearchResult: ...


@runtime_checkable
class PipelinedPlanner(Protocol):
    """A planner that takes several jobs at once: ``submit`` now, ``collect`` the plans as they
    return (a worker pool); ``cached`` answers without a job when it can. (A pool is also a
    :class:`Planner`; a pipelined search needs only these.)"""

    def cached(self, state: int) -> SearchResult | None: ...

    def submit(self, state: int) -> None: ...

    def collect(self, timeout: float = 0.0) -> list[tuple[int, SearchResult]]: ...

    def in_flight(self) -> int: ...

    def capacity(self) -> int: ...
