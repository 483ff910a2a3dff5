"""A policy tree of the exact search: the actions at each belief, branches by observation.

A node is a belief (the worlds still possible, each with its state): its actions keep every world
together and unfinished up to the last one, which splits the worlds by observation or finishes
some; each branch names the node of the worlds that saw that observation and have not finished.
The value of a tree is exact: sum over nodes of W(node) * (cost of its actions), in the integer
weights of the search (each prior times a common power of two).

As JSON (``portal bounds --policy FILE``): ``nodes[i]`` has ``worlds`` (indices, as ``portal
check --worlds`` lists them), ``weight`` (their prior mass), ``actions`` (names) and ``branches``
(``observation`` as ``portal run`` prints it, and the child ``node``); node 0 is the start.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path

from portal_service.errors import ProblemError
from portal_service.limit.relevance import project
from portal_service.limit.stopping import LimitReached, check_deadline
from portal_service.model.problem import Problem
from portal_service.model.simulator import Simulator

FORMAT = "portal-policy/1"
INFINITY = math.inf

Belief = tuple[tuple[int, int], ...]  # ((world, state), ...) in world order


@dataclass(frozen=True)
class Segment:
    """What the search found best in one belief: in-level actions, then the exit action."""

    actions: tuple[int, ...]
    cost: int | float  # J of the belief, in the search's integer weight units (inf: unsolvable)


@dataclass
class Node:
    worlds: tuple[int, ...]
    actions: tuple[int, ...]
    branches: dict[int, int] = field(default_factory=dict)  # observation of the last action -> node


@dataclass
class PolicyTree:
    nodes: list[Node]
    value: int | float  # exact, in weight units (divide by the total weight for the expectation)
    scale: int  # the common denominator of the weights
    solved: bool = False
    root: int = 0

    @property
    def segments(self) -> list[Segment]:
        return [Segment(n.actions, 0) for n in self.nodes]

    def run(self, sim: Simulator, problem: Problem, world: int) -> list[int]:
        """The actions the policy takes in ``world`` until its goal (raises if it leaves the tree)."""
        state = problem.initial_state(world)
        node = self.nodes[self.root]
        done: list[int] = []
        while not sim.is_goal(state):
            if not node.actions:
                raise ValueError(f"world {world}: the policy has no action at node {self.nodes.index(node)}")
            for action in node.actions:
                step = sim.step(state, action)
                state = step.state
                done.append(action)
                if sim.is_goal(state):
                    return done
            child = node.branches.get(step.observation)
            if child is None:
                raise ValueError(f"world {world}: the policy has no branch for this observation")
            node = self.nodes[child]
        return done

    def expected_value(self, problem: Problem) -> float:
        total = sum(Fraction(p) for _w, p, _s in problem.iter_worlds()) * self.scale
        return float(Fraction(self.value) / total) if self.value < INFINITY else INFINITY

    # ---- JSON ------------------------------------------------------------------------------

    def to_json(self, problem: Problem, sim: Simulator, lower: float | None = None) -> dict:
        names = [a.name for a in problem.task.actions]
        prob = [p for _w, p, _s in problem.iter_worlds()]
        nodes = []
        for i, n in enumerate(self.nodes):
            nodes.append({"id": i, "worlds": list(n.worlds), "weight": round(sum(prob[w] for w in n.worlds), 12),
                          "actions": [names[a] for a in n.actions],
                          "branches": [{"observation": sim.describe_observation(o), "node": c}
                                       for o, c in n.branches.items()]})
        out = {"format": FORMAT, "scenario": problem.files.label, "problem_id": problem.problem_id,
               "worlds": problem.n_worlds, "solved": self.solved, "value": self.expected_value(problem),
               "nodes": nodes}
        if lower is not None:
            out["lower"] = lower
        return out

    def write(self, path: str | Path, problem: Problem, sim: Simulator, lower: float | None = None) -> None:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        Path(path).write_text(json.dumps(self.to_json(problem, sim, lower), indent=1))


def read_policy(path: str | Path, problem: Problem, sim: Simulator) -> PolicyTree:
    """A policy file written for ``problem``; ProblemError names the file if it is not one."""
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, ValueError) as exc:
        raise ProblemError(path, f"cannot read the policy: {exc}") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise ProblemError(path, f"not a policy file (format {FORMAT!r} expected)")
    if data.get("problem_id") != problem.problem_id:
        raise ProblemError(path, f"the policy was written for another problem ({data.get('scenario')!r}, "
                                 f"id {data.get('problem_id')}), not {problem.files.label!r}")
    index = problem.task.action_index
    # Observations are matched by their text; the simulator's int encodings are rebuilt per node.
    nodes = []
    try:
        for raw in data["nodes"]:
            actions = tuple(index[name] for name in raw["actions"])
            nodes.append(Node(tuple(raw["worlds"]), actions, {b["observation"]: b["node"] for b in raw["branches"]}))
    except (KeyError, TypeError) as exc:
        raise ProblemError(path, f"malformed policy node ({type(exc).__name__}: {exc})") from None
    tree = PolicyTree(nodes, value=INFINITY, scale=1, solved=bool(data.get("solved")))
    _encode_branches(tree, problem, sim)
    return tree


def _encode_branches(tree: PolicyTree, problem: Problem, sim: Simulator) -> None:
    """Turn branch keys given as observation texts into the simulator's observations, by
    following each node's worlds (every world of a node sees its branch's observation)."""
    states = {w: problem.initial_state(w) for w in range(problem.n_worlds)}
    at = {0: {w: states[w] for w in tree.nodes[0].worlds}}
    for i, node in enumerate(tree.nodes):
        here = at.get(i, {})
        texts = dict(node.branches)
        node.branches = {}
        for w, s in here.items():
            if not node.actions:
                continue
            for a in node.actions:
                step = sim.step(s, a)
                s = step.state
            if sim.is_goal(s):
                continue
            text = sim.describe_observation(step.observation)
            if text in texts:
                child = texts[text]
                node.branches[step.observation] = child
                at.setdefault(child, {})[w] = s


def _advance(sim: Simulator, belief: Belief, actions, cost: list[int], prior: list[int]):
    """Run ``actions`` from ``belief`` until the worlds split or one finishes (or the actions end).

    Returns (actions used, their weighted cost, last observation -> child belief)."""
    weight = sum(prior[w] for w, _s in belief)
    used, paid = [], 0
    for action in actions:
        groups: dict[int, list[tuple[int, int]]] = {}
        finished = False
        for w, s in belief:
            step = sim.step(s, action)
            if sim.is_goal(step.state):
                finished = True
                groups.setdefault(step.observation, [])
            else:
                groups.setdefault(step.observation, []).append((w, step.state))
        used.append(action)
        paid += weight * cost[action]
        if finished or len(groups) > 1:
            return tuple(used), paid, {o: tuple(g) for o, g in groups.items() if g}
        (obs, group), = groups.items()
        belief = tuple(group)
    return tuple(used), paid, ({obs: belief} if used else {})


# Which world's cheapest plan to follow where the search has no solved segment: the most likely,
# or the one with the most probability per unit of cost to reach its goal (the index rule of
# searching for one object; much the better at N = 8), or the nearest.
RULES = {"likely": lambda p, d: p, "ratio": lambda p, d: Fraction(p, max(1, d)), "nearest": lambda p, d: (-d, p)}


def complete_policy(problem: Problem, sim: Simulator, dist, exact: dict[Belief, Segment], prior: list[int],
                    cost: list[int], scale: int, deadline: float | None = None) -> PolicyTree:
    """A policy over every world: the search's solved segments where it has them, elsewhere the
    cheapest plan of one world of the belief chosen by a rule of :data:`RULES` (lowest index on
    ties), followed until the worlds' observations part or one finishes; of the rules' trees, the
    one of least value. Its value is exact.

    With a ``deadline``, the rules are tried in turn until it passes; the best tree finished by
    then is returned, and :class:`LimitReached` is raised if none was."""
    trees = []
    for rule in RULES.values():
        try:
            trees.append(_complete(problem, sim, dist, exact, prior, cost, scale, rule, deadline))
        except LimitReached:
            if not trees:
                raise
            break
    return min(trees, key=lambda t: t.value)


def _chosen_plan(belief: Belief, prior: list[int], dist, rule) -> tuple[int, ...]:
    """The cheapest plan of the world ``rule`` picks in ``belief`` (none if no world can reach
    its goal). The most-likely rule needs the distances of the likeliest worlds only."""
    if rule is RULES["likely"]:
        for _key, w, s in sorted(((-prior[w], w, s) for w, s in belief)):
            if dist(s) < INFINITY:
                return dist.plan(s)
        return ()
    reachable = [(rule(prior[w], dist(s)), -w, s) for w, s in belief if dist(s) < INFINITY]
    return dist.plan(max(reachable)[2]) if reachable else ()


def _complete(problem, sim, dist, exact, prior, cost, scale, rule, deadline=None) -> PolicyTree:
    root: Belief = tuple((w, project(sim, s)) for w, _p, s in problem.iter_worlds())
    nodes: list[Node] = []
    value = 0
    solved = True
    todo = [(root, None, None)]  # (belief, parent node, observation)
    while todo:
        check_deadline(deadline)
        belief, parent, obs = todo.pop()
        index = len(nodes)
        if parent is not None:
            nodes[parent].branches[obs] = index
        seg = exact.get(belief)
        if seg is not None and seg.cost < INFINITY and seg.actions:
            actions = seg.actions
        else:
            solved = False
            actions = _chosen_plan(belief, prior, dist, rule)
        used, paid, children = _advance(sim, belief, actions, cost, prior)
        if not used:
            value = INFINITY
        value += paid
        nodes.append(Node(tuple(w for w, _s in belief), used))
        for o, child in sorted(children.items(), reverse=True):
            todo.append((child, index, o))
    return PolicyTree(nodes, value, scale, solved)
