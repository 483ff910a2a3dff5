"""States with the atoms nothing reads left out: an exact reduction of the limit's state spaces.

An atom is *read* if a precondition, the goal, a conditional effect's condition, an observation
rule or the body of an axiom whose head is read mentions it. An atom nothing reads never changes
which actions apply, what they do to read atoms, what the robot observes or whether the goal
holds, so two states that differ only in unread atoms have the same cost-to-go in every world and
give the same observations: dropping those atoms (a bit mask on every state) changes no value and
no policy. Knowledge flags that a translation keeps for both literals of a sensed fact (the
robot "knows the door is closed", read by no action) are such atoms, and each doubles a world's
state space.

:class:`ProjectedSimulator` is the simulator over the masked states, for the limit's searches
and distance sources (not for the SAS+ table, whose variables need every atom).
"""

from __future__ import annotations

from portal_service.model.observation import Step
from portal_service.model.problem import Problem
from portal_service.model.simulator import Simulator


def read_atoms(problem: Problem) -> int:
    """The mask of the atoms something reads (see the module docstring)."""
    task = problem.task
    read = task.goal_pos | task.goal_neg
    for mask in problem.observation_masks:
        read |= mask
    for action in task.actions:
        for variant in action.variants():
            read |= variant.pre | variant.pre_neg
            for effect in variant.effects:
                read |= effect.cond | effect.cond_neg
    axioms = [ax for stratum in task.axiom_strata for ax in stratum]
    changed = True
    while changed:
        changed = False
        for ax in axioms:
            if read & ax.head and (ax.cond | ax.cond_neg) & ~read:
                read |= ax.cond | ax.cond_neg
                changed = True
    return read


class ProjectedSimulator:
    """A :class:`Simulator` whose states keep only the atoms of ``mask``; the rest of the
    simulator's interface is the simulator's own."""

    def __init__(self, sim: Simulator, mask: int):
        self.base = sim
        self.mask = mask
        self.problem = sim.problem

    def project(self, state: int) -> int:
        return state & self.mask

    def step(self, state: int, action: int) -> Step:
        step = self.base.step(state, action)
        return Step(step.state & self.mask, step.observation, step.reward)

    def step_all(self, states, action: int):
        nxt, out = self.base.step_all(states, action)
        mask = self.mask
        return [s & mask for s in nxt], out

    def successors(self, state: int) -> list[tuple[int, int]]:
        mask = self.mask
        return [(a, t & mask) for a, t in self.base.successors(state)]

    def __getattr__(self, name):
        return getattr(self.base, name)


def projected(sim: Simulator) -> Simulator | ProjectedSimulator:
    """``sim`` over its read atoms, or ``sim`` itself where every atom is read."""
    mask = read_atoms(sim.problem)
    if mask == (1 << sim.problem.task.n_atoms) - 1:
        return sim
    return ProjectedSimulator(sim, mask)


def project(sim, state: int) -> int:
    """``state`` as ``sim``'s states are (masked where ``sim`` is a projection)."""
    return sim.project(state) if isinstance(sim, ProjectedSimulator) else state
