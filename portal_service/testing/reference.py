"""Reference implementations: the plain code a fast path replaced, kept so that tests can check
the fast path gives the same result and benchmarks can measure what it gains."""

from __future__ import annotations


def plain_expand(self, h, a, planned):
    """Portal._insert_action_node as Rollout did it, with step() per particle: the reference."""
    from portal_service.solvers.portal import ActionNode, ObservationNode
    ha = ActionNode(h, a)
    h.children[a] = ha
    total = h.belief.total
    for s_alt, count in h.belief.items():
        alt = self.sim.step(s_alt, a)
        child = ha.children.get(alt.observation)
        if child is None:
            child = ObservationNode(ha, alt.observation, h.depth + 1, meaningful=alt.observation != planned)
            ha.children[alt.observation] = child
        child.belief.add(alt.state, count)
        ha.value += count * alt.reward / total
    for child in ha.children.values():
        self._mark_terminal(child)
    return ha
