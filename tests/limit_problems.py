"""Small contingent-planning problems with knowledge flags, written by hand for the limit's tests:
a doors-like grid, a unix-like directory tree and a colorballs-like grid (many worlds).

Each function returns the three texts of a problem folder (domain, problem, uncertainty); the
tests write them with ``conftest.write_problem``. Preconditions refer only to what the robot knows
(the knowledge rule of docs/MODELLING.md): a door is passed only once sensed open, a file is
moved only from the directory where ``ls`` showed it, a ball is taken only where it was seen and
binned only once its colour was read.
"""

from __future__ import annotations

DOORS_DOMAIN = """
(define (domain doors)
  (:requirements :strips :typing :negative-preconditions :conditional-effects)
  (:types cell)
  (:predicates (robot-at ?c - cell) (adj ?a ?b - cell) (door ?c - cell) (open ?c - cell)
               (known-open ?c - cell) (known-closed ?c - cell))
  (:action move
    :parameters (?a ?b - cell)
    :precondition (and (robot-at ?a) (adj ?a ?b) (not (door ?b)))
    :effect (and (not (robot-at ?a)) (robot-at ?b)))
  (:action pass
    :parameters (?a ?b - cell)
    :precondition (and (robot-at ?a) (adj ?a ?b) (door ?b) (known-open ?b))
    :effect (and (not (robot-at ?a)) (robot-at ?b)))
  (:action sense-door
    :parameters (?a ?b - cell)
    :precondition (and (robot-at ?a) (adj ?a ?b) (door ?b))
    :effect (and (when (open ?b) (known-open ?b)) KNOWN_CLOSED)))
"""


def doors(rows: int, columns: int, weights: dict[int, list[float]] | None = None,
          both_flags: bool = False) -> tuple[str, str, str]:
    """A grid of ``rows`` x ``columns`` cells ``p<row>-<col>``; every even column is a wall with
    one open door, in a row unknown (uniform unless ``weights[col]`` gives the rows' weights).
    The robot starts in the middle row of column 1 and must reach the middle row of the last
    column (CLG's doors: one ``oneof`` per wall). It senses a door from a cell next to it
    (``sense-door``, which reveals ``(open door)``) and passes only a door it sensed open.
    ``both_flags``: sensing a closed door also sets ``(known-closed door)``, as a translation
    that keeps both literals' knowledge (K-translation) does; nothing reads it, but it makes
    the states of one world many more."""
    mid = (rows + 1) // 2
    cells = [f"p{r}-{c}" for r in range(1, rows + 1) for c in range(1, columns + 1)]
    walls = [c for c in range(2, columns + 1, 2) if c < columns]
    init = [f"(robot-at p{mid}-1)"]
    for c in walls:
        init += [f"(door p{r}-{c})" for r in range(1, rows + 1)]
    for r in range(1, rows + 1):
        for c in range(1, columns + 1):
            for dr, dc in ((0, 1), (0, -1), (1, 0), (-1, 0)):
                r2, c2 = r + dr, c + dc
                if not (1 <= r2 <= rows and 1 <= c2 <= columns):
                    continue
                init.append(f"(adj p{r}-{c} p{r2}-{c2})")
    problem = (f"(define (problem doors-{rows}x{columns}) (:domain doors)\n"
               f"  (:objects {' '.join(cells)} - cell)\n"
               f"  (:init {' '.join(init)})\n"
               f"  (:goal (robot-at p{mid}-{columns})))\n")
    entities = []
    for c in walls:
        w = (weights or {}).get(c) or [1.0] * rows
        total = sum(w)
        cands = ", ".join(f'{{ facts = ["(open p{r}-{c})"], p = {w[r - 1] / total!r} }}' for r in range(1, rows + 1))
        entities.append(f'[[entity]]\nname = "door{c}"\ncandidates = [{cands}]\n')
    uncertainty = "\n".join(entities) + '\n[[observe]]\naction = "sense-door"\nreveals = ["(open ?b)"]\n'
    closed = "(when (not (open ?b)) (known-closed ?b))" if both_flags else ""
    return DOORS_DOMAIN.replace("KNOWN_CLOSED", closed), problem, uncertainty


UNIX_DOMAIN = """
(define (domain unix)
  (:requirements :strips :typing :negative-preconditions :conditional-effects)
  (:types dir)
  (:predicates (cwd ?d - dir) (child ?p ?c - dir) (file-in ?d - dir) (found ?d - dir) (root ?d - dir)
               (known-absent ?d - dir))
  (:action cd-down
    :parameters (?p ?c - dir)
    :precondition (and (cwd ?p) (child ?p ?c))
    :effect (and (not (cwd ?p)) (cwd ?c)))
  (:action cd-up
    :parameters (?c ?p - dir)
    :precondition (and (cwd ?c) (child ?p ?c))
    :effect (and (not (cwd ?c)) (cwd ?p)))
  (:action ls
    :parameters (?d - dir)
    :precondition (cwd ?d)
    :effect (and (when (file-in ?d) (found ?d)) KNOWN_ABSENT))
  (:action mv-to-root
    :parameters (?d ?r - dir)
    :precondition (and (cwd ?d) (found ?d) (root ?r))
    :effect (and (not (file-in ?d)) (file-in ?r))))
"""


def unix(tree: dict[str, list[str]], leaves: dict[str, float], root: str = "root",
         both_flags: bool = False) -> tuple[str, str, str]:
    """A directory tree (parent -> children); the file is in one of ``leaves`` (dir -> weight);
    ``ls`` in the current directory reveals whether the file is there; the goal is the file in
    the root, moved by ``mv-to-root`` from the directory where ``ls`` found it. ``both_flags``:
    an ``ls`` that does not find it sets ``(known-absent dir)`` (read by nothing)."""
    dirs = [root] + [c for children in tree.values() for c in children]
    init = [f"(cwd {root})", f"(root {root})"] + [f"(child {p} {c})" for p, cs in tree.items() for c in cs]
    problem = (f"(define (problem unix) (:domain unix)\n  (:objects {' '.join(dirs)} - dir)\n"
               f"  (:init {' '.join(init)})\n  (:goal (file-in {root})))\n")
    total = sum(leaves.values())
    cands = ", ".join(f'{{ facts = ["(file-in {d})"], p = {w / total!r} }}' for d, w in leaves.items())
    uncertainty = (f'[[entity]]\nname = "file"\ncandidates = [{cands}]\n\n'
                   '[[observe]]\naction = "ls"\nreveals = ["(file-in ?d)"]\n')
    absent = "(when (not (file-in ?d)) (known-absent ?d))" if both_flags else ""
    return UNIX_DOMAIN.replace("KNOWN_ABSENT", absent), problem, uncertainty


# CLG's unix-2 (bonetblai/cp2fsc-and-replanner, benchmarks/replanner/CLG/unix): a binary tree
# three levels deep below the root; the file in one of the 12 directories two or three down.
UNIX2_TREE = {"root": ["s1", "s2"], "s1": ["s11", "s12"], "s2": ["s21", "s22"], "s11": ["s111", "s112"],
              "s12": ["s121", "s122"], "s21": ["s211", "s212"], "s22": ["s221", "s222"]}
UNIX2_PLACES = ("s11", "s21", "s12", "s22", "s111", "s211", "s121", "s221", "s112", "s212", "s122", "s222")


def unix2(both_flags: bool = False) -> tuple[str, str, str]:
    """CLG's unix-2 tree, the file uniformly in one of its 12 places."""
    return unix(UNIX2_TREE, {d: 1.0 for d in UNIX2_PLACES}, both_flags=both_flags)


def unix_balanced(depth: int, branching: int) -> tuple[str, str, str]:
    """A full tree of ``branching`` children per directory, ``depth`` levels below the root, the
    file uniformly in one of its leaves."""
    tree: dict[str, list[str]] = {}
    level = ["root"]
    for _ in range(depth):
        nxt = []
        for d in level:
            kids = [f"{d}{i}" if d != "root" else f"d{i}" for i in range(1, branching + 1)]
            tree[d] = kids
            nxt += kids
        level = nxt
    return unix(tree, {d: 1.0 for d in level})


COLORBALLS_DOMAIN = """
(define (domain colorballs)
  (:requirements :strips :typing :negative-preconditions :conditional-effects)
  (:types cell ball colour)
  (:predicates (robot-at ?c - cell) (adj ?a ?b - cell) (ball-at ?b - ball ?c - cell) (colour ?b - ball ?k - colour)
               (bin ?c - cell ?k - colour) (seen ?b - ball) (holding ?b - ball) (hand-empty)
               (known-colour ?b - ball ?k - colour) (binned ?b - ball))
  (:action move
    :parameters (?a ?b - cell)
    :precondition (and (robot-at ?a) (adj ?a ?b))
    :effect (and (not (robot-at ?a)) (robot-at ?b) (forall (?x - ball) (not (seen ?x)))))
  (:action look
    :parameters (?c - cell)
    :precondition (robot-at ?c)
    :effect (forall (?x - ball) (when (ball-at ?x ?c) (seen ?x))))
  (:action take
    :parameters (?x - ball ?c - cell)
    :precondition (and (robot-at ?c) (ball-at ?x ?c) (seen ?x) (hand-empty))
    :effect (and (not (ball-at ?x ?c)) (holding ?x) (not (hand-empty))))
  (:action read-colour
    :parameters (?x - ball)
    :precondition (holding ?x)
    :effect (forall (?k - colour) (when (colour ?x ?k) (known-colour ?x ?k))))
  (:action drop-in-bin
    :parameters (?x - ball ?c - cell ?k - colour)
    :precondition (and (robot-at ?c) (holding ?x) (known-colour ?x ?k) (bin ?c ?k))
    :effect (and (not (holding ?x)) (hand-empty) (binned ?x))))
"""


def colorballs(size: int, balls: int, colours: int = 2) -> tuple[str, str, str]:
    """A ``size`` x ``size`` grid; each ball in an unknown cell with an unknown colour (uniform);
    the robot looks in its cell (reveals the balls there), takes a ball it saw, reads its colour
    and drops it in the bin of that colour (one bin per colour, in the cells in row order, as
    CLG's colorballs-2-2 has them). Goal:
    every ball binned. Worlds: (size^2 * colours)^balls."""
    cells = [f"c{r}-{c}" for r in range(1, size + 1) for c in range(1, size + 1)]
    names = [f"b{i}" for i in range(1, balls + 1)]
    kinds = [f"k{i}" for i in range(1, colours + 1)]
    init = ["(robot-at c1-1)", "(hand-empty)"] + [f"(bin {cells[(i - 1) % len(cells)]} {k})"
                                                  for i, k in enumerate(kinds, 1)]
    for r in range(1, size + 1):
        for c in range(1, size + 1):
            for dr, dc in ((0, 1), (0, -1), (1, 0), (-1, 0)):
                if 1 <= r + dr <= size and 1 <= c + dc <= size:
                    init.append(f"(adj c{r}-{c} c{r + dr}-{c + dc})")
    problem = (f"(define (problem colorballs-{size}-{balls}) (:domain colorballs)\n"
               f"  (:objects {' '.join(cells)} - cell {' '.join(names)} - ball {' '.join(kinds)} - colour)\n"
               f"  (:init {' '.join(init)})\n"
               f"  (:goal (and {' '.join(f'(binned {b})' for b in names)})))\n")
    entities = []
    for b in names:
        place = ", ".join(f'{{ facts = ["(ball-at {b} {c})"], p = {1 / len(cells)!r} }}' for c in cells)
        colour = ", ".join(f'{{ facts = ["(colour {b} {k})"], p = {1 / len(kinds)!r} }}' for k in kinds)
        entities.append(f'[[entity]]\nname = "{b}-place"\ncandidates = [{place}]\n')
        entities.append(f'[[entity]]\nname = "{b}-colour"\ncandidates = [{colour}]\n')
    uncertainty = ("\n".join(entities) + '\n[[observe]]\naction = "look"\nreveals = ["(ball-at ?x ?c)"]\n'
                   '\n[[observe]]\naction = "read-colour"\nreveals = ["(colour ?x ?k)"]\n')
    return COLORBALLS_DOMAIN, problem, uncertainty
