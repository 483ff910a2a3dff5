"""POMCP's search tree: parallel lists indexed by node id, as BasicPOMCP.jl keeps it.

Observation nodes (histories h): visits ``h_n``, particles ``h_belief``, the entities found and
the ground sense actions done on the history (``h_found``, ``h_sensed``, bitsets for the reward
shaping), and their action nodes (``h_children``, None until expanded, with the actions
``h_actions``). Action nodes (ha): visits ``a_n``, value ``a_q``, action ``a_action`` and the
observation nodes under them (``a_children``: observation -> node id, None until one exists).

Re-rooting leaves the old root's other subtrees in the lists; :meth:`POMCPTree.compact` keeps only
a root's subtree, at a cost in proportion to what it keeps, so POMCP compacts only now and then
(the same tree either way, so the same actions).
"""

from __future__ import annotations

from portal_service.model.belief import ParticleBelief


class POMCPTree:
    __slots__ = ("h_n", "h_belief", "h_found", "h_sensed", "h_children", "h_actions",
                 "a_n", "a_q", "a_action", "a_children", "compacted")

    def __init__(self):
        self.h_n: list[int] = []
        self.h_belief: list[ParticleBelief] = []
        self.h_found: list[int] = []
        self.h_sensed: list[int] = []
        self.h_children: list[tuple[int, ...] | None] = []  # action node ids, None until expanded
        self.h_actions: list[tuple[int, ...] | None] = []  # their actions
        self.a_n: list[int] = []
        self.a_q: list[float] = []
        self.a_action: list[int] = []
        self.a_children: list[dict[int, int] | None] = []  # observation -> observation node
        self.compacted = 0  # observation nodes the last compaction kept

    def __len__(self) -> int:
        """Observation nodes held."""
        return len(self.h_n)

    def new_hnode(self, belief: ParticleBelief, found: int, sensed: int) -> int:
        h = len(self.h_n)
        self.h_n.append(0)
        self.h_belief.append(belief)
        self.h_found.append(found)
        self.h_sensed.append(sensed)
        self.h_children.append(None)
        self.h_actions.append(None)
        return h

    def expand(self, h: int, actions: tuple[int, ...]) -> tuple[int, ...]:
        """Create the action nodes of h, one per action in ``actions``."""
        ids = []
        for action in actions:
            ids.append(len(self.a_n))
            self.a_n.append(0)
            self.a_q.append(0.0)
            self.a_action.append(action)
            self.a_children.append(None)
        children = tuple(ids)
        self.h_children[h] = children
        self.h_actions[h] = actions
        return children

    def child(self, h: int, action: int, observation: int) -> int | None:
        """The observation node under h's action node of ``action`` for ``observation``."""
        for an in self.h_children[h] or ():
            if self.a_action[an] == action:
                kids = self.a_children[an]
                return kids.get(observation) if kids else None
        return None

    def compact(self, root: int) -> tuple["POMCPTree", int]:
        """A tree of the subtree under ``root`` alone, and the root's id in it (0)."""
        new = POMCPTree()
        mapping = {root: new.new_hnode(self.h_belief[root], self.h_found[root], self.h_sensed[root])}
        queue = [root]
        while queue:
            h = queue.pop()
            new_h = mapping[h]
            new.h_n[new_h] = self.h_n[h]
            if self.h_children[h] is None:
                continue
            ids = []
            for an in self.h_children[h]:
                new_an = len(new.a_n)
                ids.append(new_an)
                new.a_n.append(self.a_n[an])
                new.a_q.append(self.a_q[an])
                new.a_action.append(self.a_action[an])
                kids = self.a_children[an]
                if kids is None:
                    new.a_children.append(None)
                    continue
                new_kids = {}
                for obs, child in kids.items():
                    new_kids[obs] = mapping[child] = new.new_hnode(self.h_belief[child], self.h_found[child],
                                                                   self.h_sensed[child])
                    queue.append(child)
                new.a_children.append(new_kids)
            new.h_children[new_h] = tuple(ids)
            new.h_actions[new_h] = self.h_actions[h]
        new.compacted = len(new.h_n)
        return new, mapping[root]
