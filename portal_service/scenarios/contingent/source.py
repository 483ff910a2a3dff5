"""The contingent-planning PDDL of CLG, K-replanner, SDR and CPOR, read into plain records.

What the format adds to classical PDDL, and how it is read here:

- ``:init`` may hold ``(unknown A)`` (A may be true or false), ``(oneof L1 ... Ln)`` (exactly one
  of the literals holds) and ``(or L1 ... Ln)`` (at least one holds) beside the known facts; a
  fact neither stated nor uncertain is false (closed world);
- an action may have ``:observe A`` (one or more atoms): after it, the robot sees whether each
  holds;
- ``(:hidden ...)`` names the true world a simulator should use; it is not part of the planning
  problem (every world that fits ``:init`` is possible) and is skipped.

Whatever else the reader meets that the conversion could not be faithful to (``(invariant ...)``,
``either`` types, numeric fluents, derived predicates, non-deterministic effects) it refuses with
:class:`ConversionRefused`, one line naming the file and the construct.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from portal_service.errors import ProblemError
from portal_service.scenarios.contingent.sexpr import SExpr, SExprError, parse

Atom = tuple[str, ...]  # ("at", "p1-1"): predicate, then arguments
Literal = tuple[bool, Atom]  # (True, atom) or (False, atom) for its negation


class ConversionRefused(ProblemError):
    """The contingent problem uses something this project cannot express faithfully."""


@dataclass
class Action:
    name: str
    parameters: list[tuple[str, str]]  # (?x, type)
    precondition: SExpr | None
    effect: SExpr | None
    observe: list[SExpr]  # the observed atoms, with the action's variables


@dataclass
class ContingentDomain:
    path: Path
    name: str
    types: list[str]  # the :types section's tokens as written ("pos", "obj", "-", "object", ...)
    parents: dict[str, str]  # type -> its parent type
    constants: list[tuple[str, str]]  # (name, type)
    predicates: dict[str, list[tuple[str, str]]]  # name -> [(?x, type)]
    actions: list[Action]


@dataclass
class Constraint:
    """An ``:init`` constraint over literals: ``oneof`` (exactly one) or ``or`` (at least one)."""

    kind: str
    literals: list[Literal]


@dataclass
class ContingentProblem:
    path: Path
    name: str
    objects: list[tuple[str, str]]
    facts: set[Atom]
    false_facts: set[Atom]  # (not A) stated in :init
    unknown: set[Atom]
    constraints: list[Constraint]
    goal: SExpr
    hidden_ignored: int = 0
    sections: list[str] = field(default_factory=list)


def read_sexpr(path: Path) -> SExpr:
    if not path.is_file():
        raise ProblemError(path, "file not found")
    try:
        return parse(path.read_text(encoding="latin-1"))
    except SExprError as exc:
        raise ProblemError(path, f"invalid PDDL: {exc}") from None


def typed_list(path: Path, items: list, where: str) -> list[tuple[str, str]]:
    """``?a ?b - t ?c`` -> [(?a, t), (?b, t), (?c, object)]."""
    out: list[tuple[str, str]] = []
    pending: list[str] = []
    i = 0
    while i < len(items):
        item = items[i]
        if item == "-":
            if i + 1 >= len(items):
                raise ConversionRefused(path, f"{where}: '-' without a type")
            typ = items[i + 1]
            if not isinstance(typ, str):
                raise ConversionRefused(path, f"{where}: type {_text(typ)} (either-types) cannot be expressed; "
                                              "give each name one type")
            out.extend((name, typ) for name in pending)
            pending = []
            i += 2
            continue
        if not isinstance(item, str):
            raise ConversionRefused(path, f"{where}: expected names, found {_text(item)}")
        pending.append(item)
        i += 1
    out.extend((name, "object") for name in pending)
    return out


def _text(expr: SExpr) -> str:
    from portal_service.scenarios.contingent.sexpr import format_sexpr

    return format_sexpr(expr, 0, 10**9)


def atom_of(path: Path, expr: SExpr, where: str) -> Atom:
    if isinstance(expr, str) or not expr or not all(isinstance(e, str) for e in expr):
        raise ConversionRefused(path, f"{where}: expected an atom like (at p1), found {_text(expr)}")
    return tuple(expr)


def literal_of(path: Path, expr: SExpr, where: str) -> Literal:
    if isinstance(expr, list) and expr and expr[0] == "not":
        if len(expr) != 2:
            raise ConversionRefused(path, f"{where}: malformed negation {_text(expr)}")
        return False, atom_of(path, expr[1], where)
    return True, atom_of(path, expr, where)


def _define_parts(path: Path, tree: SExpr, kind: str) -> tuple[str, list]:
    if not (isinstance(tree, list) and len(tree) >= 2 and tree[0] == "define" and isinstance(tree[1], list)
            and len(tree[1]) == 2 and tree[1][0] == kind):
        raise ProblemError(path, f"invalid PDDL: expected (define ({kind} NAME) ...)")
    return tree[1][1], tree[2:]


def parse_types(path: Path, tokens: list) -> dict[str, str]:
    return {name: parent for name, parent in typed_list(path, tokens, ":types")}


def _action(path: Path, body: list) -> Action:
    if not body or not isinstance(body[0], str):
        raise ProblemError(path, "invalid PDDL: an :action without a name")
    name, rest = body[0], body[1:]
    keys: dict[str, list] = {}
    current = None
    for item in rest:
        if isinstance(item, str) and item.startswith(":"):
            current = item
            if current in keys:
                raise ProblemError(path, f"invalid PDDL: action {name}: {current} given twice")
            keys[current] = []
        elif current is None:
            raise ProblemError(path, f"invalid PDDL: action {name}: {_text(item)} before any keyword")
        else:
            keys[current].append(item)
    unknown = sorted(set(keys) - {":parameters", ":precondition", ":effect", ":observe"})
    if unknown:
        raise ConversionRefused(path, f"action {name}: {unknown[0]} is not part of the contingent format "
                                      "this converter reads (:parameters, :precondition, :effect, :observe)")
    params = keys.get(":parameters", [[]])
    if len(params) != 1 or not isinstance(params[0], list):
        raise ProblemError(path, f"invalid PDDL: action {name}: :parameters must be one list")

    def one(key: str) -> SExpr | None:
        values = keys.get(key)
        if not values:
            return None
        if len(values) != 1:
            raise ProblemError(path, f"invalid PDDL: action {name}: {key} takes one formula")
        return values[0] if values[0] != [] else None

    observe = []
    for item in keys.get(":observe", []):
        if isinstance(item, list) and item and item[0] == "probabilistic":
            raise ConversionRefused(path, f"action {name}: :observe {_text(item)} is noisy sensing; this "
                                          "project's observations are deterministic")
        if isinstance(item, list) and item and item[0] == "and":
            observe.extend(item[1:])
        else:
            observe.append(item)
    for item in observe:
        atom_of(path, item, f"action {name}: :observe")
    return Action(name, typed_list(path, params[0], f"action {name}: :parameters"), one(":precondition"),
                  one(":effect"), observe)


def parse_domain(path: str | Path) -> ContingentDomain:
    path = Path(path)
    name, sections = _define_parts(path, read_sexpr(path), "domain")
    types: list[str] = []
    constants: list[tuple[str, str]] = []
    predicates: dict[str, list[tuple[str, str]]] = {}
    actions: list[Action] = []
    for section in sections:
        if not isinstance(section, list) or not section or not isinstance(section[0], str):
            raise ProblemError(path, f"invalid PDDL: unexpected {_text(section)}")
        head, body = section[0], section[1:]
        if head == ":requirements":
            continue  # the converted domain states its own
        if head == ":types":
            types = list(body)
        elif head == ":constants":
            constants = typed_list(path, body, ":constants")
        elif head == ":predicates":
            for pred in body:
                if not isinstance(pred, list) or not pred or not isinstance(pred[0], str):
                    raise ProblemError(path, f"invalid PDDL: malformed predicate {_text(pred)}")
                predicates[pred[0]] = typed_list(path, pred[1:], f"predicate {pred[0]}")
        elif head == ":action":
            actions.append(_action(path, body))
        elif head == ":functions":
            if body:
                raise ConversionRefused(path, ":functions: numeric fluents are not part of the contingent "
                                              "benchmarks this converter reads")
        elif head == ":derived":
            raise ConversionRefused(path, ":derived: derived predicates in a contingent domain are not supported "
                                          "(the converter adds its own for knowledge)")
        else:
            raise ConversionRefused(path, f"{head}: not part of the contingent format this converter reads")
    return ContingentDomain(path, name, types, parse_types(path, types), constants, predicates, actions)


def _read_init(path: Path, items: list, problem: ContingentProblem) -> None:
    for item in items:
        if not isinstance(item, list) or not item:
            raise ConversionRefused(path, f":init: unexpected {_text(item)}")
        head = item[0]
        if head == "and":
            _read_init(path, item[1:], problem)
        elif head == "not":
            problem.false_facts.add(literal_of(path, item, ":init")[1])
        elif head == "unknown":
            if len(item) != 2:
                raise ConversionRefused(path, f":init: malformed {_text(item)}")
            problem.unknown.add(atom_of(path, item[1], ":init: unknown"))
        elif head in ("oneof", "or"):
            literals = [literal_of(path, lit, f":init: {head}") for lit in item[1:]]
            if not literals:
                raise ConversionRefused(path, f":init: an empty ({head})")
            problem.constraints.append(Constraint(head, literals))
        elif head in ("invariant", "imply", "forall", "exists", "="):
            raise ConversionRefused(path, f":init: ({head} ...) cannot be expressed: an initial state is "
                                          "known facts plus oneof, or and unknown constraints here")
        else:
            problem.facts.add(atom_of(path, item, ":init"))


def parse_problem(path: str | Path) -> ContingentProblem:
    path = Path(path)
    name, sections = _define_parts(path, read_sexpr(path), "problem")
    problem = ContingentProblem(path, name, [], set(), set(), set(), [], ["and"])
    goal = None
    for section in sections:
        if not isinstance(section, list) or not section or not isinstance(section[0], str):
            raise ProblemError(path, f"invalid PDDL: unexpected {_text(section)}")
        head, body = section[0], section[1:]
        problem.sections.append(head)
        if head == ":domain":
            continue
        if head == ":objects":
            problem.objects = typed_list(path, body, ":objects")
        elif head == ":init":
            _read_init(path, body, problem)
        elif head == ":goal":
            if len(body) != 1:
                raise ProblemError(path, "invalid PDDL: :goal takes one formula")
            goal = body[0]
        elif head == ":hidden":
            problem.hidden_ignored += 1
        else:
            raise ConversionRefused(path, f"{head}: not part of the contingent format this converter reads")
    if goal is None:
        raise ProblemError(path, "invalid PDDL: no :goal")
    problem.goal = goal
    return problem
