"""The knowledge rule of contingent planning, written into the domain as PDDL.

In the contingent format an action may be applied only where its precondition is *known* (true in
every world the robot cannot rule out) and the goal must be known at the end. Here every world's
state also carries what the robot knows, in facts that have the same value in every world of a
belief (they follow from the history alone):

- one ``entity`` object per entity and one ``candidate`` object per candidate, ``(candidate-of ?c
  ?e)``, and ``(ruled-out ?c)`` once an observation contradicted candidate ``?c``;
- for a predicate P with atoms that depend on an entity: ``(P-depends-on ?e args)`` (static: the
  atom depends on entity ``?e``) and ``(P-given ?c args)``, the atom's value in the worlds of
  candidate ``?c``. Where some effect sets P under a condition that can differ between worlds
  (localize's moves, medpks's staining), every effect on P is repeated on ``P-given`` for each
  candidate with its condition read in that candidate's worlds, so ``P-given`` follows each
  candidate's worlds as the state follows the true world (the tags of Palacios and Geffner's
  translations, one tag per candidate). Where P only changes unconditionally (a move in unix, a
  pick-up in colorballs), ``P-given`` is the static initial value and ``(P-settled args)`` says an
  action has since set the atom, to the same value in every world;
- ``(possibly-P args)`` and ``(possibly-not-P args)``, derived: some candidate not ruled out has
  the atom true (false). A precondition or goal literal ``(P args)`` on such a predicate is
  joined by ``(not (possibly-not-P args))``, ``(not (P args))`` by ``(not (possibly-P args))``.

A sensing action rules out the candidates whose value of the observed atom differs from what it
observed. Entities are independent and every dependent atom depends on one entity, so the
candidates left are exactly the belief and the knowledge is exact: nothing is known earlier or
later than in the contingent semantics.
"""

from __future__ import annotations

from pathlib import Path

from portal_service.scenarios.contingent.sexpr import SExpr, format_sexpr
from portal_service.scenarios.contingent.source import Action, Atom, ContingentDomain, ConversionRefused

CANDIDATE_TYPE = "candidate"
ENTITY_TYPE = "entity"
CANDIDATE_OF = "candidate-of"
RULED_OUT = "ruled-out"
CONNECTIVES = ("and", "or", "not", "imply", "forall", "exists", "when")


def given(pred: str) -> str:
    return f"{pred}-given"


def depends(pred: str) -> str:
    return f"{pred}-depends-on"


def settled(pred: str) -> str:
    return f"{pred}-settled"


def possibly(pred: str, positive: bool) -> str:
    return f"possibly-{pred}" if positive else f"possibly-not-{pred}"


def _text(expr: SExpr) -> str:
    return format_sexpr(expr, 0, 10**9)


def conjuncts(formula: SExpr | None) -> list[SExpr]:
    if formula is None or formula == [] or formula == ["and"]:
        return []
    if isinstance(formula, list) and formula[0] == "and":
        return [c for sub in formula[1:] for c in conjuncts(sub)]
    return [formula]


def predicates_in(formula: SExpr) -> set[str]:
    """Predicates an (unground) formula mentions."""
    if isinstance(formula, str) or not formula:
        return set()
    head = formula[0]
    if head in ("and", "or", "not", "imply", "when"):
        return set().union(*(predicates_in(f) for f in formula[1:]))
    if head in ("forall", "exists"):
        return predicates_in(formula[2])
    if head == "=":
        return set()
    return {head}


def is_atom(expr: SExpr) -> bool:
    return (isinstance(expr, list) and bool(expr) and all(isinstance(a, str) for a in expr)
            and expr[0] not in CONNECTIVES and expr[0] != "=")


class Translator:
    """Rewrites a contingent domain's actions and goal under the knowledge rule.

    ``tracked``: predicates with atoms that depend on an entity; ``conditional``: those of them
    that some effect sets under a condition that can differ; ``changed``: predicates any action
    changes. ``variable`` and ``part`` are the candidate and entity variables, names no action uses.
    """

    def __init__(self, domain: ContingentDomain, tracked: set[str], conditional: set[str], changed: set[str],
                 variable: str, part: str):
        self.domain = domain
        self.tracked = tracked
        self.conditional = conditional & tracked
        self.settling = (tracked - conditional) & changed  # change only unconditionally: one flag each
        self.var = variable
        self.part = part
        self.used_possibly: set[tuple[str, bool]] = set()

    # ---- preconditions and goal -----------------------------------------------------------

    def with_knowledge(self, formula: SExpr | None, where: str, path: Path) -> SExpr | None:
        """``formula`` with, beside each literal on a tracked predicate, the literal that says no
        candidate left contradicts it."""
        parts = conjuncts(formula)
        extra: list[SExpr] = []
        for part in parts:
            positive, atom = True, part
            if isinstance(part, list) and part and part[0] == "not":
                positive, atom = False, part[1]
            if is_atom(atom):
                if atom[0] in self.tracked:
                    self.used_possibly.add((atom[0], not positive))
                    extra.append(["not", [possibly(atom[0], not positive), *atom[1:]]])
                continue
            hidden = predicates_in(part) & self.tracked
            if hidden:
                raise ConversionRefused(path, f"{where}: {_text(part)} is a formula over the uncertain predicate "
                                              f"{sorted(hidden)[0]}; only literals can be required to be known "
                                              "(a known disjunction is not a disjunction of known facts)")
        if not parts and not extra:
            return None
        return ["and", *parts, *extra]

    # ---- effects ------------------------------------------------------------------------------

    def in_candidate(self, formula: SExpr, positive: bool = True) -> SExpr:
        """``formula`` (a condition) read in the worlds of candidate ``self.var`` of entity ``self.part``."""
        head = formula[0] if isinstance(formula, list) and formula else None
        if head == "and":
            return ["and" if positive else "or", *(self.in_candidate(f, positive) for f in formula[1:])]
        if head == "or":
            return ["or" if positive else "and", *(self.in_candidate(f, positive) for f in formula[1:])]
        if head == "not":
            return self.in_candidate(formula[1], not positive)
        if head == "imply":
            return self.in_candidate(["or", ["not", formula[1]], formula[2]], positive)
        if head in ("forall", "exists"):
            quantifier = head if positive else ("exists" if head == "forall" else "forall")
            return [quantifier, formula[1], self.in_candidate(formula[2], positive)]
        itself = formula if positive else ["not", formula]
        if head is None or head == "=" or head not in self.tracked:
            return itself
        dep = [depends(head), self.part, *formula[1:]]
        val = [given(head), self.var, *formula[1:]]
        val = val if positive else ["not", val]
        if head in self.settling:
            done = [settled(head), *formula[1:]]
            return ["or", ["and", dep, ["not", done], val], ["and", ["or", ["not", dep], done], itself]]
        return ["or", ["and", dep, val], ["and", ["not", dep], itself]]

    def candidate_effects(self, flat: list) -> list[SExpr]:
        """Each effect on a conditional predicate repeated on its ``P-given`` for every candidate;
        each effect on a settling predicate marks the atom settled."""
        out: list[SExpr] = []
        for variables, conditions, literal in flat:
            positive = literal[0] != "not"
            atom = literal if positive else literal[1]
            quantified: list[str] = []
            for v, t in variables:
                quantified += [v, "-", t]
            if atom[0] in self.conditional:
                guard = ["and", *self._candidate_guard(atom), *(self.in_candidate(c) for c in conditions)]
                value = [given(atom[0]), self.var, *atom[1:]]
                out.append(["forall", [*quantified, *self._bound()],
                            ["when", guard, value if positive else ["not", value]]])
            elif atom[0] in self.settling:
                effect: SExpr = [settled(atom[0]), *atom[1:]]
                if conditions:
                    effect = ["when", ["and", *conditions], effect]
                out.append(["forall", quantified, effect] if quantified else effect)
        return out

    def sensing_effects(self, action: Action, flat: list, path: Path) -> list[SExpr]:
        """What a sensing action rules out: each candidate whose worlds would have shown otherwise."""
        changed = {(lit[1] if lit[0] == "not" else lit)[0] for _v, _c, lit in flat}
        out: list[SExpr] = []
        for atom in action.observe:
            pred = atom[0]
            if pred in changed:
                raise ConversionRefused(path, f"action {action.name}: it changes {pred} and observes "
                                              f"{_text(atom)}; the observation is of the state after the action, "
                                              "which this translation does not express")
            if pred not in self.tracked:
                continue
            guard = self._candidate_guard(atom)
            if pred in self.settling:
                guard.append(["not", [settled(pred), *atom[1:]]])
            val = [given(pred), self.var, *atom[1:]]
            out.append(["forall", self._bound(), ["and",
                        ["when", ["and", *guard, atom, ["not", val]], [RULED_OUT, self.var]],
                        ["when", ["and", *guard, ["not", atom], val], [RULED_OUT, self.var]]]])
        return out

    def _bound(self) -> list[str]:
        return [self.var, "-", CANDIDATE_TYPE, self.part, "-", ENTITY_TYPE]

    def _candidate_guard(self, atom: SExpr) -> list[SExpr]:
        """``?c`` is a candidate of ``?e``, the entity ``atom`` depends on."""
        return [[CANDIDATE_OF, self.var, self.part], [depends(atom[0]), self.part, *atom[1:]]]

    # ---- declarations ---------------------------------------------------------------------

    def new_predicates(self) -> set[str]:
        names = {RULED_OUT, CANDIDATE_OF, "chosen"}
        for pred in self.tracked:
            names |= {given(pred), depends(pred), settled(pred), possibly(pred, True), possibly(pred, False)}
        return names

    def predicate_declarations(self, with_chosen: bool) -> list[SExpr]:
        out: list[SExpr] = [[RULED_OUT, self.var, "-", CANDIDATE_TYPE],
                            [CANDIDATE_OF, self.var, "-", CANDIDATE_TYPE, self.part, "-", ENTITY_TYPE]]
        if with_chosen:
            out.append(["chosen", self.var, "-", CANDIDATE_TYPE])
        for pred in sorted(self.tracked):
            params = self._params(pred)
            out.append([given(pred), self.var, "-", CANDIDATE_TYPE, *params])
            out.append([depends(pred), self.part, "-", ENTITY_TYPE, *params])
            if pred in self.settling:
                out.append([settled(pred), *params])
        for pred, positive in sorted(self.used_possibly):
            out.append([possibly(pred, positive), *self._params(pred)])
        return out

    def derived(self) -> list[tuple[SExpr, SExpr]]:
        """(head, formula) of each ``possibly-`` predicate a precondition or goal uses."""
        out: list[tuple[SExpr, SExpr]] = []
        for pred, positive in sorted(self.used_possibly):
            names = [f"?a{i}" for i in range(len(self.domain.predicates[pred]))]
            val = [given(pred), self.var, *names]
            body: list[SExpr] = ["and", *self._candidate_guard([pred, *names]), ["not", [RULED_OUT, self.var]],
                                 val if positive else ["not", val]]
            if pred in self.settling:
                body.append(["not", [settled(pred), *names]])
            out.append(([possibly(pred, positive), *self._params(pred)],
                        ["exists", self._bound(), body]))
        return out

    def _params(self, pred: str) -> list[str]:
        out: list[str] = []
        for i, (_name, typ) in enumerate(self.domain.predicates[pred]):
            out += [f"?a{i}", "-", typ]
        return out


def atom_text(atom: Atom) -> str:
    return "(" + " ".join(atom) + ")"
