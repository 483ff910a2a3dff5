"""Ground a PDDL domain and problem once, with Fast Downward's own parser and grounder.

The result is a :class:`GroundTask`: fluent atoms numbered 0..n-1, and ground actions whose
preconditions and effects are bitmasks over those atoms, so that a state is a Python ``int``.
Whatever Fast Downward's translator accepts is kept in that form: a conditional effect (also
under ``forall``) is a condition mask pair and effect masks, evaluated on the state before the
action; a disjunctive or existential precondition, which Fast Downward splits into several
operators of one name, is one ground action with alternative preconditions; a derived predicate
is a set of ground axioms in strata, and derived atoms are state bits recomputed from the basic
ones after every step; an action's cost is Fast Downward's (``(increase (total-cost) N)``; 1 for
every action where the problem has no ``total-cost`` metric).

Uncertainty changes the initial state, not the actions. We therefore ground from the *union*
initial state (the known facts plus every candidate fact of every uncertain entity). Relaxed
reachability is monotone in the initial state, so the ground actions and fluent atoms found from
the union cover every possible world. Predicates that hold candidate facts are forced to be
fluent (a never-applicable action that adds them is added to the domain), because Fast Downward
would otherwise treat a predicate no action changes (``person-at``) as static and evaluate it
against the union state, which is true in no single world.
"""

from __future__ import annotations

import contextlib
import io
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Sequence

from fast_downward.translate import normalize, options as fd_options, pddl, pddl_parser
from fast_downward.translate import axiom_rules as fd_axiom_rules
from fast_downward.translate import instantiate as fd_instantiate

from portal_service.errors import ProblemError
from portal_service.limits import MAX_NESTING

NEVER_PREDICATE = "__portal_never"
FLUENT_ACTION_PREFIX = "__portal_fluent_"

_ATOM_RE = re.compile(r"^\(\s*([^\s()]+)((?:\s+[^\s()]+)*)\s*\)$")


def parse_atom(text: str) -> tuple[str, tuple[str, ...]]:
    """``"(at cup t1)"`` -> ``("at", ("cup", "t1"))``; names are lower-cased as PDDL is."""
    match = _ATOM_RE.match(text.strip())
    if not match:
        raise ValueError(f"not a PDDL atom: {text!r} (expected e.g. '(at cup table1)')")
    return match.group(1).lower(), tuple(a.lower() for a in match.group(2).split())


def format_atom(predicate: str, args: Sequence[str]) -> str:
    return "(" + " ".join((predicate, *args)) + ")"


def normal_action_name(text: str) -> str:
    """An action as a plan line names it, one space between words: ``"(Cut )"`` -> ``"(cut)"``."""
    return "(" + " ".join(text.strip().strip("()").lower().split()) + ")"


def fd_atom_name(atom: pddl.Atom) -> str:
    return format_atom(atom.predicate, atom.args)


@dataclass(frozen=True)
class ConditionalEffect:
    """``(when cond effect)``, ground: fires when ``cond`` holds and ``cond_neg`` does not, in the
    state before the action."""

    cond: int
    cond_neg: int
    add: int
    delete: int


@dataclass(frozen=True)
class GroundAction:
    """One ground action; preconditions and effects are bitmasks over the fluent atoms.

    ``pre``/``pre_neg``/``add``/``delete`` are the unconditional part; ``effects`` the
    conditional ones. ``alternatives`` are further (precondition, effects) variants of the same
    action, where Fast Downward split a disjunctive or existential precondition: the action is
    applicable when any variant is, and does what the first applicable variant does (the
    variants come from one PDDL action, so they agree wherever more than one applies).
    """

    index: int
    name: str  # "(move c1 c2)", as Fast Downward writes it in a plan
    schema: str
    args: tuple[str, ...]
    pre: int
    pre_neg: int
    add: int
    delete: int
    cost: int = 1
    effects: tuple[ConditionalEffect, ...] = ()
    alternatives: tuple["GroundAction", ...] = ()

    @property
    def plain(self) -> bool:
        """Four masks say everything (no conditional effect, no alternative precondition)."""
        return not self.effects and not self.alternatives

    def variants(self) -> tuple["GroundAction", ...]:
        return (self, *self.alternatives)

    def variant(self, state: int) -> "GroundAction | None":
        """The first variant applicable in ``state``, or None."""
        for v in (self, *self.alternatives):
            if state & v.pre == v.pre and not state & v.pre_neg:
                return v
        return None

    def applicable(self, state: int) -> bool:
        return self.variant(state) is not None

    def apply(self, state: int) -> int:
        """The basic atoms after the action (derived atoms are the task's to recompute); add wins
        over delete, as in Fast Downward."""
        v = self.variant(state) or self
        add, delete = v.add, v.delete
        for e in v.effects:
            if state & e.cond == e.cond and not state & e.cond_neg:
                add |= e.add
                delete |= e.delete
        return (state & ~delete) | add


@dataclass(frozen=True)
class GroundAxiom:
    """A ground axiom of a derived predicate: ``head`` (a bit) holds when ``cond`` holds and
    ``cond_neg`` does not (negation as failure on lower strata)."""

    cond: int
    cond_neg: int
    head: int


@dataclass(frozen=True)
class Schema:
    """What the uncertainty file may refer to: an action schema's parameter names and types."""

    name: str
    parameters: tuple[tuple[str, str], ...]  # (?c, cell)


@dataclass
class GroundTask:
    domain_path: str
    problem_path: str
    domain_name: str
    atoms: tuple[str, ...]  # fluent atoms, "(at cup t1)"; bit i is atoms[i]
    atom_index: dict[str, int]
    static_facts: frozenset[str]  # atoms true in every state (needed to write PDDL problems)
    actions: tuple[GroundAction, ...]
    action_index: dict[str, int]
    goal_pos: int
    goal_neg: int
    known_init: int  # fluent atoms true in problem.pddl's :init
    objects: dict[str, str]  # object -> type
    type_objects: dict[str, tuple[str, ...]]  # type (and supertypes) -> objects
    predicates: dict[str, tuple[str, ...]]  # predicate -> argument types
    schemas: dict[str, Schema]
    requirements: tuple[str, ...] = field(default=())
    derived_mask: int = 0  # bits of derived atoms (computed, never set by an action or :init)
    axiom_strata: tuple[tuple[GroundAxiom, ...], ...] = ()  # in evaluation order
    has_costs: bool = False  # the problem minimises total-cost

    @property
    def n_atoms(self) -> int:
        return len(self.atoms)

    def derive(self, state: int) -> int:
        """``state`` with its derived atoms recomputed from its basic ones (stratified fixpoint:
        each stratum starts false and grows until no axiom adds a head; a negated body literal
        refers to a lower stratum, which is final by then)."""
        if not self.axiom_strata:
            return state
        state &= ~self.derived_mask
        for stratum in self.axiom_strata:
            changed = True
            while changed:
                changed = False
                for ax in stratum:
                    if not state & ax.head and state & ax.cond == ax.cond and not state & ax.cond_neg:
                        state |= ax.head
                        changed = True
        return state

    def successor(self, state: int, action: GroundAction) -> int:
        """``action`` applied to ``state`` (assumed applicable), derived atoms recomputed."""
        return self.derive(action.apply(state))

    def relaxed_rules(self) -> list[tuple[int, int]]:
        """(precondition, add) mask pairs of the delete relaxation, negative conditions dropped:
        one per action variant, one more per conditional effect (its condition joined to the
        precondition) and one per axiom. Reachability under these over-approximates the real
        one, so a goal unreachable under them is unreachable."""
        rules = []
        for action in self.actions:
            for v in action.variants():
                rules.append((v.pre, v.add))
                for e in v.effects:
                    rules.append((v.pre | e.cond, e.add))
        for stratum in self.axiom_strata:
            for ax in stratum:
                rules.append((ax.cond, ax.head))
        return rules

    def is_goal(self, state: int) -> bool:
        return state & self.goal_pos == self.goal_pos and not state & self.goal_neg

    def atoms_of(self, state: int) -> list[str]:
        """The true fluent atoms of a state, in bit order."""
        out = []
        while state:
            low = state & -state
            out.append(self.atoms[low.bit_length() - 1])
            state ^= low
        return out

    def state_of(self, atoms: Iterable[str]) -> int:
        state = 0
        for atom in atoms:
            state |= 1 << self.atom_index[atom]
        return state


# Fast Downward keeps its translator options in a module global; every entry point sets them.
# Unreachable facts must be kept: reachability is computed from the union initial state, and a
# value unreachable from it (an uncertain atom being false) is reachable in some world.
TRANSLATOR_OPTIONS = ("--keep-unreachable-facts",)


def set_translator_options(domain_path: Path | str, problem_path: Path | str) -> None:
    fd_options.set_options([str(domain_path), str(problem_path), *TRANSLATOR_OPTIONS])


def too_deep(text: str, limit: int = MAX_NESTING) -> int | None:
    """The line where ``text``'s brackets first nest deeper than ``limit`` (None: never), counted
    as Fast Downward's tokenizer sees them (``;`` comments to the end of a line) and without
    recursing, so a file too deep for the parser is refused before the parser recurses."""
    depth = 0
    for number, line in enumerate(text.splitlines(), 1):
        code = line.split(";", 1)[0]
        if "(" not in code:
            depth -= code.count(")")
            continue
        for ch in code:
            if ch == "(":
                depth += 1
                if depth > limit:
                    return number
            elif ch == ")":
                depth -= 1
    return None


def _parse(domain_path: Path, problem_path: Path) -> pddl.Task:
    for path in (domain_path, problem_path):
        if not path.is_file():
            raise ProblemError(path, "file not found")
    for path in (domain_path, problem_path):
        text = path.read_text(encoding="latin-1")
        if not text.strip():
            raise ProblemError(path, "invalid PDDL: the file is empty")
        line = too_deep(text)
        if line is not None:
            raise ProblemError(path, f"invalid PDDL: brackets nested deeper than the limit of {MAX_NESTING} "
                                     f"(line {line})")
    sink = io.StringIO()
    try:
        with contextlib.redirect_stdout(sink), contextlib.redirect_stderr(sink):
            return pddl_parser.open(str(domain_path), str(problem_path))
    except pddl_parser.ParseError as exc:
        text = " ".join(str(exc).split())
        # Fast Downward says which file it could not parse, or which part it was parsing.
        in_problem = ("Could not parse problem" in text or "Parsing problem" in text
                      or text.startswith("Error: Could not parse problem"))
        culprit = problem_path if in_problem else domain_path
        text = re.sub(r"^Error: Could not parse (domain|problem) file: \S+ Reason: ", "", text)
        raise ProblemError(culprit, f"invalid PDDL: {text}") from None
    except SystemExit as exc:  # the parser exits on unreadable files
        raise ProblemError(domain_path, " ".join(str(exc).split())) from None
    except (AssertionError, KeyError, ValueError, TypeError, AttributeError, IndexError, StopIteration) as exc:
        raise ProblemError(problem_path, f"invalid PDDL: {type(exc).__name__}: {exc}") from None
    except RecursionError:  # not expected below MAX_NESTING; never a traceback if it happens
        raise ProblemError(domain_path, "invalid PDDL: nested too deep for the parser") from None


def _check_types(task: pddl.Task, domain_path: Path, problem_path: Path) -> None:
    """Every type used must be declared (Fast Downward fails obscurely, or not at all, otherwise)."""
    declared = {t.name for t in task.types} | {"object"}
    for action in task.actions:
        for param in action.parameters:
            if param.type_name not in declared:
                raise ProblemError(domain_path, f"action {action.name}: parameter {param.name} has undeclared "
                                                f"type {param.type_name!r}")
    for pred in task.predicates:
        for arg in pred.arguments:
            if arg.type_name not in declared:
                raise ProblemError(domain_path, f"predicate {pred.name}: undeclared type {arg.type_name!r}")
    for obj in task.objects:
        if obj.type_name not in declared:
            where = domain_path if obj.name in {c.name for c in getattr(task, "constants", [])} else problem_path
            raise ProblemError(where, f"object {obj.name}: undeclared type {obj.type_name!r}")


def _force_fluent(task: pddl.Task, predicates: Iterable[str]) -> None:
    """Add a never-applicable action adding each predicate, so the grounder keeps it fluent."""
    task.predicates.append(pddl.Predicate(NEVER_PREDICATE, []))
    by_name = {p.name: p for p in task.predicates}
    for name in sorted(set(predicates)):
        pred = by_name[name]
        params = [pddl.TypedObject(f"?x{i}", arg.type_name) for i, arg in enumerate(pred.arguments)]
        effect = pddl.Effect([], pddl.Truth(), pddl.Atom(name, [p.name for p in params]))
        task.actions.append(
            pddl.Action(FLUENT_ACTION_PREFIX + name, params, len(params),
                        pddl.Atom(NEVER_PREDICATE, []), [effect], None)
        )


def _axiom_strata(fd_axioms) -> list[list]:
    """Fast Downward's ground axioms in strata, as its translator layers them (all kept: a
    derived atom may matter only to a ``reveals`` pattern, which the translator cannot see)."""
    if not fd_axioms:
        return []
    heads = [ax.effect for ax in fd_axioms]
    clusters = fd_axiom_rules.compute_clusters(fd_axioms, heads, [])
    layers = fd_axiom_rules.compute_axiom_layers(clusters, "min")
    strata: dict[int, list] = {}
    for ax in fd_axiom_rules.get_axioms(clusters):
        strata.setdefault(layers[ax.effect], []).append(ax)
    return [strata[k] for k in sorted(strata)]


def load_fd_task(domain_path: str | Path, problem_path: str | Path) -> pddl.Task:
    """Parse with Fast Downward's parser (unnormalized); it refuses what it cannot translate
    (numeric fluents other than total-cost, fractional costs)."""
    domain_path, problem_path = Path(domain_path), Path(problem_path)
    task = _parse(domain_path, problem_path)
    _check_types(task, domain_path, problem_path)
    return task


def prepare_union_task(task: pddl.Task, union_atoms: Iterable[str], fluent_predicates: Iterable[str]) -> pddl.Task:
    """Add the candidate facts to :init and force their predicates fluent (mutates ``task``)."""
    present = {fd_atom_name(a) for a in task.init if isinstance(a, pddl.Atom)}
    for text in union_atoms:
        if text not in present:
            pred, args = parse_atom(text)
            task.init.append(pddl.Atom(pred, list(args)))
            present.add(text)
    _force_fluent(task, fluent_predicates)
    return task


def ground(domain_path: str | Path, problem_path: str | Path,
           union_atoms: Sequence[str] = (), fluent_predicates: Sequence[str] = (),
           task: pddl.Task | None = None) -> GroundTask:
    """Ground the task from the union initial state (see the module docstring).

    ``task`` is the parsed task when the caller has it already (it is modified).
    """
    domain_path, problem_path = Path(domain_path), Path(problem_path)
    if task is None:
        task = load_fd_task(domain_path, problem_path)
    objects = {o.name: o.type_name for o in task.objects}
    predicates = {p.name: tuple(a.type_name for a in p.arguments) for p in task.predicates}
    schemas = {
        a.name: Schema(a.name, tuple((p.name, p.type_name) for p in a.parameters)) for a in task.actions
    }
    type_objects = {t: tuple(sorted(objs)) for t, objs in
                    fd_instantiate.get_objects_by_type(task.objects, task.types).items()}
    # The parser adds (= o o) for every object; those are not facts a problem file states.
    known_init_names = {fd_atom_name(a) for a in task.init if isinstance(a, pddl.Atom) and a.predicate != "="}
    prepare_union_task(task, union_atoms, fluent_predicates)

    set_translator_options(domain_path, problem_path)
    has_costs = bool(task.use_min_cost_metric)
    sink = io.StringIO()
    try:
        with contextlib.redirect_stdout(sink), contextlib.redirect_stderr(sink):
            normalize.normalize(task)
            (_reachable, fluent_facts, fd_actions, goal_list, fd_axioms, _params) = fd_instantiate.explore(task)
            strata = _axiom_strata(fd_axioms)
    except pddl_parser.ParseError as exc:  # the axioms are not stratifiable
        raise ProblemError(domain_path, " ".join(str(exc).split()).removeprefix("Error: ")) from None
    except (AssertionError, KeyError, ValueError, TypeError, AttributeError) as exc:
        raise ProblemError(domain_path, f"grounding failed: {type(exc).__name__}: {exc}") from None
    except SystemExit as exc:  # the translator exits on a derived predicate in :init, and says why
        said = " ".join(str(exc.code if exc.code is not None else "").split()).removeprefix("error: ")
        raise ProblemError(problem_path, said or "the translator refused the task") from None
    if goal_list is None:
        raise ProblemError(problem_path, "the goal contradicts facts that never change")

    def literal_atom(lit) -> str:
        return fd_atom_name(lit.positive() if lit.negated else lit)

    names = set()
    for lit in fluent_facts:
        names.add(fd_atom_name(lit))
    for act in fd_actions:
        for lit in act.precondition:
            names.add(literal_atom(lit))
        for cond, lit in act.add_effects + act.del_effects:
            names.add(fd_atom_name(lit))
            names.update(literal_atom(c) for c in cond)
    for stratum in strata:
        for ax in stratum:
            names.add(fd_atom_name(ax.effect))
            names.update(literal_atom(c) for c in ax.condition)
    for lit in goal_list:
        names.add(literal_atom(lit))
    names.discard(format_atom(NEVER_PREDICATE, ()))
    atoms = tuple(sorted(names))
    atom_index = {a: i for i, a in enumerate(atoms)}

    def masks(literals) -> tuple[int, int]:
        pos = neg = 0
        for lit in literals:
            if lit.negated:
                neg |= 1 << atom_index[fd_atom_name(lit.positive())]
            else:
                pos |= 1 << atom_index[fd_atom_name(lit)]
        return pos, neg

    def variant(act, index: int, schema: str, args: tuple[str, ...]) -> GroundAction:
        pre, pre_neg = masks(act.precondition)
        add = delete = 0
        conditional: dict[tuple[int, int], list[int]] = {}  # condition -> [add, delete]
        for cond, lit in act.add_effects:
            if cond:
                conditional.setdefault(masks(cond), [0, 0])[0] |= 1 << atom_index[fd_atom_name(lit)]
            else:
                add |= 1 << atom_index[fd_atom_name(lit)]
        for cond, lit in act.del_effects:
            if cond:
                conditional.setdefault(masks(cond), [0, 0])[1] |= 1 << atom_index[fd_atom_name(lit)]
            else:
                delete |= 1 << atom_index[fd_atom_name(lit)]
        effects = tuple(ConditionalEffect(c, n, a, d) for (c, n), (a, d) in sorted(conditional.items()))
        return GroundAction(index, normal_action_name(act.name), schema, args, pre, pre_neg, add, delete & ~add, act.cost, effects)

    by_name: dict[str, list] = {}
    for act in fd_actions:
        # "(cut )", as Fast Downward names an action without parameters, is "(cut)" here
        by_name.setdefault(normal_action_name(act.name), []).append(act)
    actions: list[GroundAction] = []
    action_index: dict[str, int] = {}
    for name in sorted(by_name):
        schema, *args = name.strip("()").split()
        if schema.startswith(FLUENT_ACTION_PREFIX):
            continue
        index = len(actions)
        # Fast Downward split a disjunctive or existential precondition into these operators;
        # their order is the translator's, which is deterministic.
        variants = [variant(act, index, schema, tuple(args)) for act in by_name[name]]
        costs = {v.cost for v in variants}
        if len(costs) > 1:
            raise ProblemError(domain_path, f"action {name}: its cost differs between the cases of its "
                                            f"precondition ({sorted(costs)})")
        first = variants[0]
        ga = GroundAction(index, name, schema, tuple(args), first.pre, first.pre_neg, first.add, first.delete,
                          first.cost, first.effects, tuple(variants[1:]))
        action_index[name] = index
        actions.append(ga)

    goal_pos, goal_neg = masks(goal_list)
    derived_mask = 0
    ground_strata = []
    for stratum in strata:
        out = []
        for ax in stratum:
            cond, cond_neg = masks(ax.condition)
            head = 1 << atom_index[fd_atom_name(ax.effect)]
            derived_mask |= head
            out.append(GroundAxiom(cond, cond_neg, head))
        ground_strata.append(tuple(out))

    known_init = 0
    static = set()
    for name in known_init_names:
        if name in atom_index:
            known_init |= 1 << atom_index[name]
        else:
            static.add(name)
    return GroundTask(
        domain_path=str(domain_path), problem_path=str(problem_path), domain_name=task.domain_name,
        atoms=atoms, atom_index=atom_index, static_facts=frozenset(static), actions=tuple(actions),
        action_index=action_index, goal_pos=goal_pos, goal_neg=goal_neg, known_init=known_init,
        objects=objects, type_objects=type_objects, predicates=predicates, schemas=schemas,
        requirements=tuple(task.requirements.requirements),
        derived_mask=derived_mask, axiom_strata=tuple(ground_strata), has_costs=has_costs,
    )
