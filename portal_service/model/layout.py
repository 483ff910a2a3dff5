"""Where each place of a problem is drawn: x/y coordinates for every place the robot can be.

The places are the arguments of the robot's position predicate (``robot-at ?c`` in the
built-ins), found from the domain itself: a *move* is a ground action that deletes one atom of
a predicate and adds another atom of the same predicate that differs from it in exactly one
argument, the place (``move h0 h1`` deletes ``(robot-at h0)``, adds ``(robot-at h1)``). The
predicate (and argument position) with the most moves is the robot's position; its atoms name
the places, its moves are the edges of the move graph.

Coordinates come from, first to last:

1. the problem's own coordinates (a built-in's ``scenario.toml`` ``[cells]``, read by
   :class:`~portal_service.model.problem.Problem` as ``coords``);
2. a ``layout.toml`` beside the user's three files: ``[places]`` with ``name = [x, y]``;
3. for every place still without one, an automatic layout of the move graph
   (:func:`stress_layout`: distances on the map follow the number of moves between places, a
   move about one unit long), seeded, in which the places that have coordinates stay put.

The layout is a pure function of the problem (and the seed), so a recording, the live view and
a plot of the same problem draw the same map.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Mapping, Sequence

import numpy as np

from portal_service.errors import ProblemError
from portal_service.model.grounding import GroundTask, parse_atom
from portal_service.model.problem import Problem

LAYOUT_FILE = "layout.toml"
STRESS_ITERATIONS = 300
DEFAULT_SEED = 0


@dataclass(frozen=True)
class PositionPredicate:
    """The predicate (and argument) that says where the robot is: ``(robot-at ?c)`` is
    ``PositionPredicate("robot-at", 0, ())``; ``(at r1 ?l)`` is ``("at", 1, ("r1",))``:
    ``fixed`` are the other arguments, in order."""

    predicate: str
    argument: int
    fixed: tuple[str, ...]

    def place_of_atom(self, atom: str) -> str | None:
        """The place an atom of this predicate names, or None if it is not one."""
        try:
            pred, args = parse_atom(atom)
        except ValueError:
            return None
        if pred != self.predicate or len(args) != len(self.fixed) + 1:
            return None
        if args[:self.argument] + args[self.argument + 1:] != self.fixed:
            return None
        return args[self.argument]


@dataclass(frozen=True)
class Layout:
    """Every place's coordinates, the move graph's edges and how the coordinates were found.

    ``places`` keeps a stable order (sorted by name); ``edges`` are unordered pairs, each once,
    sorted; ``moves`` maps a ground action that moves the robot to its (from, to) places;
    ``source`` maps a place to ``"problem"``, ``"layout.toml"`` or ``"automatic"``."""

    places: Mapping[str, tuple[float, float]]
    edges: tuple[tuple[str, str], ...]
    position: PositionPredicate | None
    source: Mapping[str, str]
    moves: Mapping[str, tuple[str, str]]

    def move_of(self, action: str) -> tuple[str, str] | None:
        """(from, to) of a ground action that moves the robot (as a plan names it, with or
        without parentheses), else None."""
        name = "(" + " ".join(action.strip().strip("()").lower().split()) + ")"
        return self.moves.get(name)

    def place_of(self, atoms: Iterable[str]) -> str | None:
        """The robot's place in a state given by its true atoms (None if none names one)."""
        if self.position is None:
            return None
        for atom in atoms:
            place = self.position.place_of_atom(atom)
            if place is not None and place in self.places:
                return place
        return None

    def place_in(self, facts: Iterable[str]) -> str | None:
        """The first place any of ``facts`` names as an argument (``(at cup t1)`` -> ``t1``):
        where a candidate of a hidden entity is drawn."""
        for fact in facts:
            try:
                _pred, args = parse_atom(fact)
            except ValueError:
                continue
            for arg in reversed(args):  # the place is most often the last argument
                if arg in self.places:
                    return arg
        return None

    def bounds(self) -> tuple[float, float, float, float]:
        """(min x, min y, max x, max y) of the places ((0, 0, 0, 0) with none)."""
        if not self.places:
            return 0.0, 0.0, 0.0, 0.0
        xs = [p[0] for p in self.places.values()]
        ys = [p[1] for p in self.places.values()]
        return min(xs), min(ys), max(xs), max(ys)


def _moves(task: GroundTask) -> dict[PositionPredicate, dict[str, tuple[str, str]]]:
    """Every (predicate, argument, other arguments) some action moves, with the (from, to) pair
    of each ground action that moves it."""
    found: dict[PositionPredicate, dict[str, tuple[str, str]]] = {}
    parsed = [parse_atom(a) for a in task.atoms]
    for action in task.actions:
        for variant in action.variants():
            dels = _atoms_of_mask(variant.delete, parsed)
            adds = _atoms_of_mask(variant.add, parsed)
            for dpred, dargs in dels:
                for apred, aargs in adds:
                    if dpred != apred or len(dargs) != len(aargs) or dargs == aargs:
                        continue
                    differ = [i for i, (d, a) in enumerate(zip(dargs, aargs)) if d != a]
                    if len(differ) != 1:
                        continue
                    i = differ[0]
                    key = PositionPredicate(dpred, i, dargs[:i] + dargs[i + 1:])
                    found.setdefault(key, {})[action.name] = (dargs[i], aargs[i])
    return found


def _atoms_of_mask(mask: int, parsed: Sequence[tuple[str, tuple[str, ...]]]) -> list[tuple[str, tuple[str, ...]]]:
    out = []
    while mask:
        low = mask & -mask
        out.append(parsed[low.bit_length() - 1])
        mask ^= low
    return out


def position_predicate(problem: Problem) -> tuple[PositionPredicate | None, dict[str, tuple[str, str]]]:
    """The robot's position predicate and its moves, ground action -> (from, to) (None and no
    moves if no action moves anything). The predicate moved between the most pairs of places
    wins; ties go to one true in ``:init``, then to one whose name says ``robot``, then to the
    first by name."""
    task = problem.task
    moves = _moves(task)
    if not moves:
        return None, {}
    init_atoms = task.atoms_of(task.known_init)

    def rank(key: PositionPredicate) -> tuple:
        in_init = any(key.place_of_atom(a) is not None for a in init_atoms)
        return (-len(set(moves[key].values())), not in_init, "robot" not in key.predicate,
                key.predicate, key.argument, key.fixed)

    best = min(moves, key=rank)
    return best, moves[best]


def read_layout_file(path: Path) -> dict[str, tuple[float, float]]:
    """``[places]`` of a ``layout.toml``: ``name = [x, y]`` (names lower-cased, as PDDL's are).
    Raises :class:`ProblemError` naming the file and the entry at fault."""
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise ProblemError(path, f"invalid TOML: {exc}") from None
    except OSError as exc:
        raise ProblemError(path, f"cannot read: {exc.strerror or exc}") from None
    places = data.get("places", {})
    if not isinstance(places, dict):
        raise ProblemError(path, "[places] must be a table of name = [x, y]")
    out: dict[str, tuple[float, float]] = {}
    for name, xy in places.items():
        if not (isinstance(xy, list) and len(xy) == 2
                and all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in xy)):
            raise ProblemError(path, f"places.{name}: expected [x, y], two finite numbers")
        out[name.lower()] = (float(xy[0]), float(xy[1]))
    return out


def graph_distances(nodes: Sequence[str], edges: Iterable[tuple[str, str]]) -> np.ndarray:
    """Moves between every two nodes over the undirected graph (breadth-first); nodes in
    different components are one more than the longest distance apart."""
    index = {n: i for i, n in enumerate(nodes)}
    n = len(nodes)
    adjacent: list[list[int]] = [[] for _ in range(n)]
    for a, b in edges:
        if a != b and a in index and b in index:
            adjacent[index[a]].append(index[b])
            adjacent[index[b]].append(index[a])
    dist = np.full((n, n), np.inf)
    for s in range(n):
        dist[s, s] = 0.0
        frontier, d = [s], 0
        while frontier:
            d += 1
            nxt = []
            for u in frontier:
                for v in adjacent[u]:
                    if dist[s, v] == np.inf:
                        dist[s, v] = d
                        nxt.append(v)
            frontier = nxt
    finite = dist[np.isfinite(dist)]
    dist[~np.isfinite(dist)] = (finite.max() if finite.size else 0.0) + 1.0
    return dist


def _classical_mds(dist: np.ndarray) -> np.ndarray:
    """Two-dimensional classical scaling of a distance matrix, signs fixed so it is unique."""
    n = len(dist)
    centre = np.eye(n) - np.ones((n, n)) / n
    values, vectors = np.linalg.eigh(-0.5 * centre @ (dist ** 2) @ centre)
    order = np.argsort(values)[::-1][:2]
    pos = vectors[:, order] * np.sqrt(np.maximum(values[order], 0.0))
    for k in range(pos.shape[1]):
        if pos[np.argmax(np.abs(pos[:, k])), k] < 0:
            pos[:, k] = -pos[:, k]
    if pos.shape[1] < 2:
        pos = np.hstack([pos, np.zeros((n, 2 - pos.shape[1]))])
    return pos


def stress_layout(nodes: Sequence[str], edges: Iterable[tuple[str, str]],
                  fixed: Mapping[str, tuple[float, float]], rng: np.random.Generator,
                  iterations: int = STRESS_ITERATIONS) -> dict[str, tuple[float, float]]:
    """Positions for ``nodes`` whose distances follow the move graph's (stress majorization,
    Gansner, Koren and North 2004, weights 1/d^2): a grid of cells comes out as a grid, a
    corridor as a line, and every move about one unit long. Nodes in ``fixed`` keep their
    coordinates and set the unit (the median of their distance per move); the others start
    from classical scaling (no fixed node) or beside their nearest fixed nodes, jittered by
    ``rng``, so the result is a deterministic function of the inputs and the generator."""
    nodes = list(nodes)
    n = len(nodes)
    if not n:
        return {}
    index = {name: i for i, name in enumerate(nodes)}
    edges = list(edges)
    dist = graph_distances(nodes, edges)
    anchored = [index[name] for name in fixed if name in index]
    unit = 1.0
    if len(anchored) >= 2:
        ratios = [math.dist(fixed[nodes[i]], fixed[nodes[j]]) / dist[i, j]
                  for k, i in enumerate(anchored) for j in anchored[k + 1:] if dist[i, j] > 0]
        positive = [r for r in ratios if r > 0]
        unit = float(np.median(positive)) if positive else 1.0
    target = dist * unit
    free = np.ones(n, dtype=bool)
    free[anchored] = False
    if not anchored:
        pos = _classical_mds(target) + rng.normal(scale=1e-3 * unit, size=(n, 2))
    else:
        pos = np.zeros((n, 2))
        for i in anchored:
            pos[i] = fixed[nodes[i]]
        near = 1.0 / np.maximum(target[:, anchored], unit) ** 2
        pos[free] = (near[free] @ pos[anchored]) / near[free].sum(axis=1, keepdims=True)
        pos[free] += rng.normal(scale=0.3 * unit, size=(int(free.sum()), 2))
    if not free.any():
        return {name: (float(pos[i, 0]), float(pos[i, 1])) for name, i in index.items()}
    weight = np.where(target > 0, 1.0 / np.where(target > 0, target, 1.0) ** 2, 0.0)
    weight_sum = weight.sum(axis=1)
    for _ in range(iterations):
        delta = pos[:, None, :] - pos[None, :, :]
        length = np.sqrt((delta ** 2).sum(axis=2))
        scale = np.where(length > 1e-9, target / np.maximum(length, 1e-9), 0.0)
        proposal = (weight[:, :, None] * (pos[None, :, :] + scale[:, :, None] * delta)).sum(axis=1)
        proposal /= np.maximum(weight_sum, 1e-12)[:, None]
        pos[free] = proposal[free]
    if not anchored:
        pos -= pos.mean(axis=0)
    return {name: (round(float(pos[i, 0]), 4), round(float(pos[i, 1]), 4)) for name, i in index.items()}


def layout_of(problem: Problem, seed: int = DEFAULT_SEED) -> Layout:
    """The layout of a problem: its places, their coordinates and the move graph (see the
    module docstring for where coordinates come from). Raises :class:`ProblemError` for a
    malformed ``layout.toml``."""
    position, moves = position_predicate(problem)
    places: set[str] = set()
    if position is not None:
        for atom in (*problem.task.atoms, *problem.task.static_facts):
            place = position.place_of_atom(atom)
            if place is not None:
                places.add(place)
        for a, b in moves.values():
            places.update((a, b))
    given: dict[str, tuple[float, float]] = {}
    source: dict[str, str] = {}
    for name, xy in problem.coords.items():
        if name in places or position is None:
            given[name] = xy
            source[name] = "problem"
    layout_file = Path(problem.files.domain).parent / LAYOUT_FILE
    if layout_file.is_file():
        for name, xy in read_layout_file(layout_file).items():
            if name not in problem.task.objects:
                raise ProblemError(layout_file, f"places.{name}: no such object in the problem")
            given[name] = xy
            source[name] = LAYOUT_FILE
    places |= set(given)
    ordered = sorted(places)
    missing = [p for p in ordered if p not in given]
    coords = dict(given)
    if missing:
        auto = stress_layout(ordered, moves.values(), given, np.random.default_rng(seed))
        for name in missing:
            coords[name] = auto[name]
            source[name] = "automatic"
    edges = tuple(sorted({(min(a, b), max(a, b)) for a, b in moves.values() if a != b}))
    return Layout(places={p: coords[p] for p in ordered}, edges=edges, position=position,
                  source={p: source[p] for p in ordered}, moves=dict(sorted(moves.items())))
