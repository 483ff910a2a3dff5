"""A problem's grounded size, the memory a task of it is estimated to need, and both checked
against the declared limits.

The estimate is an upper estimate, in bytes, of what building the problem (the translator's
objects while grounding, the ground actions, the goal-reachability check over the worlds), the
exact world filter and the root's particles hold at their peak. A search tree's growth is not
in it: it is bounded by the budget's limits. ``python -m bench.admission_memory`` sets the
estimate beside the peak traced while building problems of several sizes, and
``tests/test_admission.py`` checks that it stays above it on small ones.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

from portal_service.errors import LimitError
from portal_service.limits import DEFAULT_LIMITS, Limits
from portal_service.model.belief import EXACT_WORLD_LIMIT
from portal_service.model.problem import REACHABILITY_CHECK_MAX_WORLDS, Problem

PROBLEM_BYTES = 2 * 1024 * 1024
"""Per problem, whatever its size: the parsed task, its object and type tables, the layout."""
ACTION_BYTES = 4 * 1024
"""Per ground action, apart from its masks: the translator's operator while grounding, the
action's record, its name and the simulator's per-action tables."""
ACTION_MASKS = 12
"""State-sized integers per ground action (preconditions, effects, observation, the simulator's)."""
WORLD_BYTES = 200
"""Per enumerated world, beside its state: the filter's entries and the enumeration's tuples."""
CHECKED_WORLD_BYTES = 64
"""Per world the goal-reachability check runs on (all of them, or a sample)."""
SAMPLED_WORLD_BYTES = 16
"""Per world, when the check samples them: the permutation the sample is drawn from."""
PARTICLE_BYTES = 120
"""Per root particle, beside its state: its entry in the particle multiset."""


def state_bytes(fluent_atoms: int) -> int:
    """What a Python int of ``fluent_atoms`` bits takes (30-bit digits after its header)."""
    return 28 + 4 * math.ceil(max(fluent_atoms, 1) / 30)


@dataclass(frozen=True)
class ProblemSizes:
    """What a problem grounds to, and the wall seconds it took to build (in the child)."""

    ground_actions: int
    fluent_atoms: int
    worlds: int
    seconds: float = 0.0

    def fields(self) -> dict:
        return asdict(self)

    @classmethod
    def from_fields(cls, fields: dict) -> "ProblemSizes":
        return cls(int(fields["ground_actions"]), int(fields["fluent_atoms"]), int(fields["worlds"]),
                   float(fields.get("seconds", 0.0)))


def sizes_of(problem: Problem, seconds: float = 0.0) -> ProblemSizes:
    return ProblemSizes(len(problem.task.actions), problem.task.n_atoms, problem.n_worlds, seconds)


def memory_estimate(sizes: ProblemSizes, particles: int = 0) -> int:
    """Bytes a task of a problem of these sizes is estimated to need at its peak, with
    ``particles`` at the root (see the module docstring)."""
    state = state_bytes(sizes.fluent_atoms)
    checked = min(sizes.worlds, REACHABILITY_CHECK_MAX_WORLDS)
    total = PROBLEM_BYTES + sizes.ground_actions * (ACTION_BYTES + ACTION_MASKS * state)
    total += checked * CHECKED_WORLD_BYTES + sizes.fluent_atoms * math.ceil(checked / 8)
    if sizes.worlds > REACHABILITY_CHECK_MAX_WORLDS:
        total += sizes.worlds * SAMPLED_WORLD_BYTES
    if sizes.worlds <= EXACT_WORLD_LIMIT:
        total += sizes.worlds * (WORLD_BYTES + state)
    total += particles * (PARTICLE_BYTES + state)
    return total


def memory_estimate_mb(sizes: ProblemSizes, particles: int = 0) -> float:
    return memory_estimate(sizes, particles) / (1024 * 1024)


def particles_of(settings) -> int:
    """The root particles a settings record asks for (0 for a solver that keeps none)."""
    value = getattr(settings, "particles", 0)
    return value if isinstance(value, int) and not isinstance(value, bool) else 0


def check_sizes(sizes: ProblemSizes, limits: Limits = DEFAULT_LIMITS, particles: int = 0,
                path: str | None = None) -> None:
    """Refuse (:class:`LimitError`, naming ``path``) a problem over a size limit, or whose
    estimated memory with ``particles`` is over ``limits.memory_mb``."""
    for name, value, maximum in (("ground_actions", sizes.ground_actions, limits.ground_actions),
                                 ("fluent_atoms", sizes.fluent_atoms, limits.fluent_atoms),
                                 ("worlds", sizes.worlds, limits.worlds)):
        if value > maximum:
            words = name.replace("_", " ")
            raise LimitError(name, f"{words} {value} is over the limit {maximum}", path)
    estimate = memory_estimate_mb(sizes, particles)
    if estimate > limits.memory_mb:
        with_particles = f" with {particles} particles" if particles else ""
        raise LimitError("memory_mb", f"a task of it is estimated to need {estimate:.0f} MiB{with_particles}, "
                                      f"over the limit {limits.memory_mb:g} MiB", path)


def describe_within(sizes: ProblemSizes, limits: Limits = DEFAULT_LIMITS, particles: int = 0) -> str:
    """One line: each size beside its limit (what ``portal check`` prints)."""
    return (f"ground actions {sizes.ground_actions} of {limits.ground_actions}, fluent atoms "
            f"{sizes.fluent_atoms} of {limits.fluent_atoms}, worlds {sizes.worlds} of {limits.worlds}, "
            f"memory estimate {memory_estimate_mb(sizes, particles):.1f} of {limits.memory_mb:g} MiB")
