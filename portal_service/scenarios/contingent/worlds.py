"""The initial belief of a contingent problem as independent parts, each with its models.

The possible initial states are the assignments to the uncertain atoms (``unknown`` ones and those
of ``oneof`` and ``or`` constraints) that satisfy every constraint, the rest of ``:init`` being
known. Atoms that share a constraint are tied; the connected sets of tied atoms (the
*components*) are independent of each other, so the states are the product of each component's
models, and the uniform prior over states (the format gives no probabilities) is the product of
uniform priors over each component's models. A component is one ``[[entity]]`` of
``uncertainty.toml`` and each of its models one candidate.

An atom that has the same value in every model of its component is not uncertain after all (the
constraints force it); it is moved to the known part.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from portal_service.scenarios.contingent.source import Atom, ContingentProblem, ConversionRefused, Literal


@dataclass(frozen=True)
class Component:
    atoms: tuple[Atom, ...]  # the uncertain atoms, in order of first mention
    models: tuple[frozenset[Atom], ...]  # each model as the set of its atoms that hold


@dataclass(frozen=True)
class InitialBelief:
    known: frozenset[Atom]  # atoms true in every initial state
    components: tuple[Component, ...]

    def component_of(self) -> dict[Atom, int]:
        return {atom: i for i, comp in enumerate(self.components) for atom in comp.atoms}


def _atom_text(atom: Atom) -> str:
    return "(" + " ".join(atom) + ")"


class _Search:
    """Every model of one component: backtracking with unit propagation over its constraints."""

    def __init__(self, atoms: list[Atom], constraints: list[tuple[str, list[Literal]]], limit: int):
        self.atoms = atoms
        self.constraints = constraints
        self.limit = limit
        self.watch: dict[Atom, list[int]] = {a: [] for a in atoms}
        for i, (_kind, lits) in enumerate(constraints):
            for _sign, atom in lits:
                self.watch[atom].append(i)
        self.models: list[frozenset[Atom]] = []
        self.exceeded = False

    def _status(self, i: int, value: dict[Atom, bool]) -> tuple[int, int, list[Literal]]:
        kind, lits = self.constraints[i]
        true = false = 0
        open_lits = []
        for sign, atom in lits:
            if atom not in value:
                open_lits.append((sign, atom))
            elif value[atom] == sign:
                true += 1
            else:
                false += 1
        return true, false, open_lits

    def _propagate(self, value: dict[Atom, bool], queue: list[Atom]) -> bool:
        while queue:
            atom = queue.pop()
            for i in self.watch[atom]:
                kind, _lits = self.constraints[i]
                true, _false, open_lits = self._status(i, value)
                if kind == "oneof" and true > 1:
                    return False
                if true == 0 and not open_lits:
                    return False
                forced: list[Literal] = []
                if kind == "oneof" and true == 1:
                    forced = [(not sign, a) for sign, a in open_lits]
                elif true == 0 and len(open_lits) == 1:
                    forced = open_lits
                for sign, a in forced:
                    if a in value:
                        if value[a] != sign:
                            return False
                        continue
                    value[a] = sign
                    queue.append(a)
        return True

    def run(self, value: dict[Atom, bool]) -> None:
        if not self._propagate(value, list(value)):
            return
        self._branch(value)

    def _branch(self, value: dict[Atom, bool]) -> None:
        if self.exceeded:
            return
        free = next((a for a in self.atoms if a not in value), None)
        if free is None:
            if len(self.models) >= self.limit:
                self.exceeded = True
                return
            self.models.append(frozenset(a for a in self.atoms if value[a]))
            return
        for choice in (True, False):
            trial = dict(value)
            trial[free] = choice
            if self._propagate(trial, [free]):
                self._branch(trial)


def initial_belief(problem: ContingentProblem, max_models: int) -> InitialBelief:
    """The components of ``problem``'s ``:init`` and their models; refused if a component has no
    model (the constraints contradict each other) or more than ``max_models``."""
    path: Path = problem.path
    order: list[Atom] = []
    seen: set[Atom] = set()

    def note(atom: Atom) -> None:
        if atom not in seen:
            seen.add(atom)
            order.append(atom)

    for c in problem.constraints:
        for _sign, atom in c.literals:
            note(atom)
    for atom in sorted(problem.unknown):
        note(atom)

    parent = {a: a for a in order}

    def find(a: Atom) -> Atom:
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    for c in problem.constraints:
        first = c.literals[0][1]
        for _sign, atom in c.literals[1:]:
            ra, rb = find(first), find(atom)
            if ra != rb:
                parent[rb] = ra
    groups: dict[Atom, list[Atom]] = {}
    for atom in order:
        groups.setdefault(find(atom), []).append(atom)

    known = set(problem.facts) - seen
    components: list[Component] = []
    for atoms in groups.values():
        members = set(atoms)
        constraints = [(c.kind, c.literals) for c in problem.constraints if c.literals[0][1] in members]
        fixed = {a: True for a in atoms if a in problem.facts}
        fixed.update({a: False for a in atoms if a in problem.false_facts and a not in problem.unknown})
        search = _Search(atoms, constraints, max_models)
        search.run(fixed)
        if search.exceeded:
            raise ConversionRefused(path, f":init: the constraints tie {len(atoms)} uncertain facts "
                                          f"({_atom_text(atoms[0])}, ...) into more than {max_models} "
                                          "joint possibilities; one entity of that many candidates is too large")
        if not search.models:
            raise ConversionRefused(path, f":init: the constraints on {_atom_text(atoms[0])} and the facts tied to "
                                          "it cannot all hold: no initial state is possible")
        always = frozenset.intersection(*search.models)
        sometimes = frozenset.union(*search.models)
        known |= always
        varying = tuple(a for a in atoms if a in sometimes and a not in always)
        if not varying:
            continue
        models = tuple(dict.fromkeys(m - always for m in search.models))
        components.append(Component(varying, models))
    return InitialBelief(frozenset(known), tuple(components))
