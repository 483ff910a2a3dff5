"""Which atoms can differ between worlds that share a history, and on which entity each depends.

Actions are deterministic and, once converted, applicable only where their preconditions are
known, so every world of a belief executes the same actions. An atom's value can then differ
between those worlds only if it is uncertain initially or an action set it under a condition that
can differ (a conditional effect whose condition mentions such an atom). That closure is
computed here over the ground conditional effects (unconditional effects give every world the
same value, so they add no dependence).

An atom *depends* on the components whose atoms it was computed from. An atom that depends on
two components ties them: knowing it tells about both jointly, so they are merged into one
entity (the product of their models; the prior stays the same). :func:`analyse` returns the
entities as groups of component indices and, for every dependent atom, its entity.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from pathlib import Path

from portal_service.scenarios.contingent.sexpr import SExpr, format_sexpr
from portal_service.scenarios.contingent.source import Atom, ContingentDomain, ContingentProblem, ConversionRefused

QUANTIFIERS = ("forall", "exists")


@dataclass(frozen=True)
class Dependence:
    entities: tuple[tuple[int, ...], ...]  # each entity: the component indices merged into it
    entity_of: dict[Atom, int]  # every dependent atom -> its entity
    merged_by: dict[int, str]  # entity -> why its components were merged (one ground effect)
    conditional: frozenset[str]  # predicates some effect sets under a condition that can differ
    widest: tuple[int, str]  # the most conditional effects one ground action gets once they are
    # repeated for every candidate, and that action


def objects_by_type(domain: ContingentDomain, problem: ContingentProblem) -> dict[str, list[str]]:
    """type -> the objects of that type or a subtype (constants first, then objects)."""
    out: dict[str, list[str]] = {}
    for name, typ in [*domain.constants, *problem.objects]:
        t, guard = typ, 0
        while True:
            out.setdefault(t, [])
            if name not in out[t]:
                out[t].append(name)
            if t == "object" or guard > 50:
                break
            t, guard = domain.parents.get(t, "object"), guard + 1
    return out


def _substitute(expr: SExpr, binding: dict[str, str]) -> SExpr:
    if isinstance(expr, str):
        return binding.get(expr, expr)
    return [_substitute(e, binding) for e in expr]


def _variables(path: Path, items: list, where: str) -> list[tuple[str, str]]:
    from portal_service.scenarios.contingent.source import typed_list

    return typed_list(path, items, where)


def condition_atoms(path: Path, formula: SExpr, objects: dict[str, list[str]]) -> set[Atom]:
    """The ground atoms a ground condition mentions (quantifiers expanded over the objects)."""
    out: set[Atom] = set()
    if isinstance(formula, str) or not formula:
        return out
    head = formula[0]
    if head in ("and", "or", "not", "imply"):
        for sub in formula[1:]:
            out |= condition_atoms(path, sub, objects)
    elif head in QUANTIFIERS:
        variables = _variables(path, formula[1], f"({head} ...)")
        for values in itertools.product(*(objects.get(t, []) for _v, t in variables)):
            binding = dict(zip((v for v, _t in variables), values))
            out |= condition_atoms(path, _substitute(formula[2], binding), objects)
    elif head != "=":
        out.add(tuple(formula))
    return out


EffectLiteral = tuple[list[tuple[str, str]], list[SExpr], SExpr]  # (quantified variables, conditions, literal)


def effect_literals(path: Path, effect: SExpr | None, where: str) -> list[EffectLiteral]:
    """An effect flattened: (quantified variables, conditions, literal) for each literal in it."""
    out: list[EffectLiteral] = []

    def walk(e: SExpr, variables: list[tuple[str, str]], conditions: list[SExpr]) -> None:
        if isinstance(e, str) or not e:
            return
        head = e[0]
        if head == "and":
            for sub in e[1:]:
                walk(sub, variables, conditions)
        elif head == "forall":
            walk(e[2], variables + _variables(path, e[1], where), conditions)
        elif head == "when":
            walk(e[2], variables, conditions + [e[1]])
        elif head in ("oneof", "probabilistic"):
            raise ConversionRefused(path, f"{where}: ({head} ...) in an effect is a non-deterministic action; "
                                          "this project's actions are deterministic")
        elif head in ("increase", "decrease", "assign"):
            raise ConversionRefused(path, f"{where}: numeric effect {format_sexpr(e, 0, 10**9)} is not supported")
        elif head == "not":
            out.append((variables, conditions, e))
        else:
            out.append((variables, conditions, e))

    walk(effect, [], [])
    return out


def _positive_static_literals(formula: SExpr | None) -> list[list[str]]:
    """The atoms of a precondition's top-level conjunction (used to prune groundings)."""
    if formula is None or isinstance(formula, str) or not formula:
        return []
    if formula[0] == "and":
        return [a for sub in formula[1:] for a in _positive_static_literals(sub)]
    if formula[0] in ("not", "or", "imply", "=", *QUANTIFIERS, "when"):
        return []
    return [formula]


def _bindings(params: list[tuple[str, str]], pruning: list[list[str]], possible: dict[str, set[Atom]],
              objects: dict[str, list[str]]):
    """Every binding of ``params`` under which each atom of ``pruning`` (of a static predicate)
    can be true; parameters bound one at a time, checking an atom once its variables are bound."""
    names = [p for p, _t in params]
    checks_at: dict[int, list[list[str]]] = {}
    for atom in pruning:
        last = max((names.index(a) for a in atom[1:] if a in names), default=-1)
        checks_at.setdefault(last, []).append(atom)

    def ok(atom: list[str], binding: dict[str, str]) -> bool:
        return tuple(binding.get(a, a) for a in atom) in possible[atom[0]]

    if not all(ok(a, {}) for a in checks_at.get(-1, [])):
        return

    def extend(i: int, binding: dict[str, str]):
        if i == len(params):
            yield dict(binding)
            return
        for value in objects.get(params[i][1], []):
            binding[names[i]] = value
            if all(ok(a, binding) for a in checks_at.get(i, [])):
                yield from extend(i + 1, binding)
        binding.pop(names[i], None)

    yield from extend(0, {})


def analyse(domain: ContingentDomain, problem: ContingentProblem, components: list[tuple[Atom, ...]],
            known: frozenset[Atom], max_candidates: int, model_counts: list[int]) -> Dependence:
    """Dependence of every atom and the entities (merged components); refused if an entity would
    have more than ``max_candidates`` candidates."""
    path = domain.path
    objects = objects_by_type(domain, problem)
    changed = {
        (lit[1][0] if lit[0] == "not" else lit[0])
        for action in domain.actions
        for _v, _c, lit in effect_literals(path, action.effect, f"action {action.name}")
    }
    uncertain = {atom for comp in components for atom in comp}
    possible: dict[str, set[Atom]] = {}
    for atom in [*known, *uncertain]:
        possible.setdefault(atom[0], set()).add(atom)

    # Ground conditional effects only: (condition atoms, effect atom, where).
    ground: list[tuple[set[Atom], Atom, str]] = []
    for action in domain.actions:
        flat = [item for item in effect_literals(path, action.effect, f"action {action.name}") if item[1]]
        if not flat:
            continue
        pruning = [a for a in _positive_static_literals(action.precondition)
                   if a[0] not in changed and a[0] in domain.predicates]
        for pred in {a[0] for a in pruning}:
            possible.setdefault(pred, set())
        for binding in _bindings(action.parameters, pruning, possible, objects):
            for variables, conditions, literal in flat:
                atom_expr = literal[1] if literal[0] == "not" else literal
                for values in itertools.product(*(objects.get(t, []) for _v, t in variables)):
                    inner = {**binding, **dict(zip((v for v, _t in variables), values))}
                    cond_atoms: set[Atom] = set()
                    for cond in conditions:
                        cond_atoms |= condition_atoms(path, _substitute(cond, inner), objects)
                    atom = tuple(_substitute(atom_expr, inner))
                    where = f"({action.name} {' '.join(binding[p] for p, _t in action.parameters)})".replace(" )", ")")
                    ground.append((cond_atoms, atom, where))

    parent = list(range(len(components)))

    def find(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    dep: dict[Atom, set[int]] = {atom: {i} for i, comp in enumerate(components) for atom in comp}
    reason: dict[int, str] = {}
    changed_any = True
    while changed_any:
        changed_any = False
        for cond_atoms, atom, where in ground:
            roots = {find(i) for a in cond_atoms for i in dep.get(a, ())}
            if not roots:
                continue
            roots |= {find(i) for i in dep.get(atom, ())}
            if len(roots) > 1:
                first, *rest = sorted(roots)
                for r in rest:
                    parent[r] = first
                reason.setdefault(first, f"{where} sets {'(' + ' '.join(atom) + ')'} from facts of "
                                         f"{len(roots)} independent parts of the initial state")
                changed_any = True
            root = find(next(iter(roots)))
            if dep.get(atom) != {root}:
                if {find(i) for i in dep.get(atom, ())} != {root}:
                    changed_any = True
                dep[atom] = {root}

    groups: dict[int, list[int]] = {}
    for i in range(len(components)):
        groups.setdefault(find(i), []).append(i)
    entities = tuple(tuple(members) for members in groups.values())
    index = {root: k for k, root in enumerate(groups)}
    for root, members in groups.items():
        size = 1
        for m in members:
            size *= model_counts[m]
        if size > max_candidates:
            raise ConversionRefused(path, f"{reason.get(root, 'conditional effects')}: tying them makes one entity of "
                                          f"{size} candidates (more than {max_candidates}); the format allows "
                                          "correlations this project can express only by enumerating them")
    entity_of = {atom: index[find(next(iter(roots)))] for atom, roots in dep.items() if roots}
    merged_by = {index[root]: text for root, text in reason.items() if root in index}
    conditional = frozenset(atom[0] for cond_atoms, atom, _w in ground if any(a in dep for a in cond_atoms))
    sizes = [1] * len(entities)
    for k, members in enumerate(entities):
        for m in members:
            sizes[k] *= model_counts[m]
    repeated: dict[str, int] = {}
    for _cond, atom, where in ground:
        if atom[0] in conditional and atom in entity_of:
            repeated[where] = repeated.get(where, 0) + sizes[entity_of[atom]]
    widest = max(((n, w) for w, n in repeated.items()), default=(0, ""))
    return Dependence(entities, entity_of, merged_by, conditional, widest)
