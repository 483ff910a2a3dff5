"""The informative actions of a node (POrTAL's ``inform="splits"``): those that tell its particles
apart by what they observe, which no plan for one known world may contain."""

from __future__ import annotations

import itertools

from portal_service.solvers.portal_tree import ObservationNode

# inform="splits" looks for informative actions among this many distinct particles of a node
# (the first in belief order, which is the order they were sampled in): enough to see a split
# any entity's candidate shows in a few percent of the worlds, and cheap (one step_all each).
SPLIT_STATES = 64


def informative_actions(sim, h: ObservationNode) -> tuple[int, ...]:
    """The actions applicable in each of h's first SPLIT_STATES distinct particles under which
    two of them observe differently without noise (a failing action would split them on its
    failure, not on what it reveals, so it is left out), in index order."""
    states = list(itertools.islice(h.belief.counts, SPLIT_STATES))
    if len(states) < 2:
        return ()
    applicable = set(sim.applicable_actions(states[0]))
    for s in states[1:]:
        applicable.intersection_update(sim.applicable_actions(s))
        if not applicable:
            return ()
    found = []
    for a in sorted(applicable):
        _successors, observations = sim.step_all(states, a)
        if any(o != observations[0] for o in observations):
            found.append(a)
    return tuple(found)
