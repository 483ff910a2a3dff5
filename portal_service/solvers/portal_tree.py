"""POrTAL's search tree: observation nodes (histories h, holding their particles B(h)) and action
nodes (ha), and the operations on values that do not depend on the search (a child's share of
its parent's value, the best child, carrying a changed value up to the root). Algorithm 1
itself, which grows the tree, is :mod:`portal_service.solvers.portal`.
"""

from __future__ import annotations

from portal_service.model.belief import ParticleBelief


class ObservationNode:
    __slots__ = ("parent", "observation", "belief", "n", "n_sim", "value", "children",
                 "meaningful", "terminal", "valued", "depth", "splits", "untried", "widened")

    def __init__(self, parent: "ActionNode | None", observation: int | None, depth: int, meaningful: bool):
        self.parent = parent
        self.observation = observation
        self.belief = ParticleBelief()
        self.n = 0
        self.n_sim = 0
        self.value = 0.0
        self.children: dict[int, ActionNode] = {}  # action -> node, in insertion order
        self.meaningful = meaningful
        self.terminal = False
        self.valued = False  # has a value of its own (children or terminal), not Approx
        self.depth = depth
        self.splits: tuple[int, ...] | None = None  # inform="splits": its informative actions, once offered
        self.untried: list[int] | None = None  # widen: the actions not offered yet, in the order they will be
        self.widened = 0  # widen: the actions offered so far


class ActionNode:
    __slots__ = ("parent", "action", "n", "value", "children")

    def __init__(self, parent: ObservationNode, action: int):
        self.parent = parent
        self.action = action
        self.n = 0
        self.value = 0.0
        self.children: dict[int, ObservationNode] = {}  # observation -> node


def share(parent: ObservationNode, child: ObservationNode, gamma: float) -> float:
    """The weight of V(hao) in V(ha): g |B(hao)| / |B(h)|."""
    return gamma * child.belief.total / parent.belief.total


def best_value(node: ObservationNode) -> float:
    """max_b V(hb)."""
    return max(child.value for child in node.children.values())


def tree_size(root: ObservationNode) -> int:
    """Observation and action nodes below and including ``root``."""
    count, stack = 0, [root]
    while stack:
        node = stack.pop()
        count += 1
        for act in node.children.values():
            count += 1
            stack.extend(act.children.values())
    return count


def root_of(node: ObservationNode) -> ObservationNode:
    """The root ``node`` hangs from (a node cut off by a real step hangs from an old root)."""
    while node.parent is not None:
        node = node.parent.parent
    return node


def propagate(node: ObservationNode, old: float, gamma: float) -> None:
    """Carry the change of V(node) from ``old`` up to the root, with Traverse's replace-a-share
    updates: V(ha) += share * (new - old), then V(h) = max_b V(hb), until nothing changes."""
    while node.parent is not None and node.value != old:
        ha = node.parent
        parent = ha.parent
        ha.value += share(parent, node, gamma) * (node.value - old)
        old = parent.value
        parent.value = best_value(parent)
        parent.valued = True
        node = parent


PRINCIPAL_VARIATION_LENGTH = 8  # actions: the branch the pictures draw, not a plan to execute


def principal_variation(root: ObservationNode, first: int | None = None,
                        length: int = PRINCIPAL_VARIATION_LENGTH) -> tuple[int, ...]:
    """The most visited path from ``root``, as its actions: from each observation node its most
    visited action child (``first`` at the root: the action chosen), from each action node its
    most visited observation child; ties go to the child inserted first. Stops at a node without
    children, a terminal one, or after ``length`` actions. A pure function of the tree (no RNG),
    walking one branch, so it costs ``length`` lookups over the children met."""
    actions: list[int] = []
    h = root
    while len(actions) < length and h.children and not h.terminal:
        if first is not None and not actions and first in h.children:
            a = first
        else:
            a = _most_visited(h.children)
        actions.append(a)
        ha = h.children[a]
        if not ha.children:
            break
        h = ha.children[_most_visited(ha.children)]
    return tuple(actions)


def _most_visited(children: dict) -> int:
    """The key of the child with the most visits, the first inserted among equals."""
    best, most = None, -1
    for key, child in children.items():
        if child.n > most:
            best, most = key, child.n
    return best
