"""Upper bounds on everything a task can ask for, declared once: plain data, read by
``portal_service.admission`` (which checks a request against them), by ``portal check`` and by
``portal serve``.

A request is checked before any work is done for it: its solver settings and budget
(:func:`portal_service.admission.check_request`), the size of its problem's texts, and, in a
child process with a wall-time and a memory limit, the problem's grounded size and the memory
a task of it is estimated to need (:func:`portal_service.admission.load_within_limits`). A
refusal is a :class:`portal_service.errors.LimitError` that names the limit.

The bounds are generous: every built-in scenario at every variant, every test and the
benchmark grids are far inside them. They are there so that no single request can ask for
unbounded time or memory, not to tune what a reasonable request may do.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Mapping

MAX_NESTING = 100
"""Brackets a PDDL file may nest. Fast Downward's parser, and the normalising and grounding
after it, recurse once or more per level; this keeps them well inside Python's recursion limit
(the parse itself refuses a deeper file, before it recurses: ``model/grounding.py``)."""

SETTING_LIMITS: Mapping[str, Mapping[str, float]] = MappingProxyType({
    # Each entry bounds a numeric field (or a property derived from the fields) of the solver's
    # settings record by its magnitude; every numeric field has one (tests/test_admission.py).
    "portal": MappingProxyType({
        "c": 1e6,
        "gamma": 1.0,
        "k": 1e6,
        # Expand compares with k * N^alpha; N^alpha must stay a finite float for any visit
        # count a tree can reach.
        "alpha": 10.0,
        "particles": 100_000,
        "min_particles": 100_000,
        "approx_samples": 100,  # one plan each per new leaf
        "dead_end_value": 1e9,
    }),
    "pomcp": MappingProxyType({
        "c": 1e6,
        "calibration": 10_000,
        "gamma": 1.0,
        "epsilon": 1.0,
        "particles": 100_000,
        "min_particles": 100_000,
        # ceil(log(epsilon) / log(gamma)): a gamma near 1 with a tiny epsilon makes every
        # simulation walk this many steps.
        "horizon": 10_000,
    }),
    "ffreplan": MappingProxyType({}),
    "hindsight": MappingProxyType({
        "samples": 1_000,  # one plan each per candidate action per decision
    }),
    "optimal": MappingProxyType({
        "time_limit": 600.0,
        "max_nodes": 10_000_000,
    }),
})


@dataclass(frozen=True)
class Limits:
    """The configured bounds (the defaults are the service's). Budgets are per action."""

    iterations: int = 1_000_000
    """Iterations per action (the first action gets the budget's first-action factor times it)."""
    seconds: float = 600.0
    """Planning seconds per action."""
    first_action_factor: float = 10.0
    """The budget's factor for the first action."""
    max_steps: int = 10_000
    """Actions a task may run before it ends as not having reached the goal."""
    file_bytes: int = 256 * 1024
    """Each of a problem's three files (the wire's limit on an inline text is the same)."""
    init_literals: int = 1024
    """Literals overriding ``:init`` (a task's problem source carries at most this many)."""
    ground_actions: int = 50_000
    """Ground actions of the grounded problem."""
    fluent_atoms: int = 20_000
    """Fluent atoms of the grounded problem (the bits of a state)."""
    worlds: int = 1_000_000
    """Possible worlds (the product of the uncertain entities' candidate counts)."""
    memory_mb: float = 1024.0
    """Memory a task of the problem is estimated to need, from its grounded size and its
    particles (``admission/sizes.py``), in MiB."""
    load_seconds: float = 10.0
    """Wall time the child process that parses and grounds a problem may take."""
    load_memory_mb: float = 1024.0
    """Address space of that child process, in MiB."""
    concurrent_loads: int = 2
    """Such child processes running at once (a load waits for a free one)."""
    settings: Mapping[str, Mapping[str, float]] = field(default_factory=lambda: SETTING_LIMITS)
    """Per solver, the magnitude bound of each numeric setting (:data:`SETTING_LIMITS`)."""


DEFAULT_LIMITS = Limits()
