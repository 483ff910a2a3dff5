"""A contingent-planning problem (CLG / K-replanner / SDR / CPOR PDDL) as a POrTAL problem folder.

``convert(domain, problem)`` reads the two files, finds the independent parts of the initial
belief (``worlds``), which atoms depend on which part (``dependence``) and writes the three files
of a folder: ``domain.pddl`` with the knowledge rule (``knowledge``), ``problem.pddl`` with the
known part of ``:init``, and ``uncertainty.toml`` with one entity per part (uniform over its
candidates) and one ``[[observe]]`` rule per sensing action. docs/MODELLING.md ("Contingent
benchmarks") says what is refused and why.
"""

from __future__ import annotations

import itertools
import os
from dataclasses import dataclass
from pathlib import Path

from portal_service.scenarios.contingent.dependence import analyse, effect_literals
from portal_service.scenarios.contingent.knowledge import (CANDIDATE_OF, CANDIDATE_TYPE, ENTITY_TYPE, Translator,
                                                            atom_text, depends, given)
from portal_service.scenarios.contingent.sexpr import SExpr, format_sexpr
from portal_service.scenarios.contingent.source import (Atom, ContingentDomain, ContingentProblem, ConversionRefused,
                                                         parse_domain, parse_problem)
from portal_service.scenarios.contingent.worlds import InitialBelief, initial_belief

# One entity's candidates are enumerated (and each is an object of the converted problem), so a
# part of the initial belief whose facts are tied into more joint possibilities than this is refused.
MAX_CANDIDATES = 4096
# An effect set under a condition that can differ between worlds is repeated for every candidate of
# its entity. Fast Downward's translator compares each delete effect of a ground action with each
# of its add effects, so grounding time grows with the square of this count: beyond it a problem
# takes minutes to load in every process that plans for it, and is refused.
MAX_REPEATED_EFFECTS = 5000

REQUIREMENTS = [":typing", ":negative-preconditions", ":disjunctive-preconditions", ":existential-preconditions",
                ":universal-preconditions", ":conditional-effects", ":derived-predicates"]


@dataclass(frozen=True)
class EntitySummary:
    name: str
    candidates: int
    merged_from: int  # components of the initial belief merged into it
    merged_by: str  # why they were merged ("" for one component)


@dataclass(frozen=True)
class Conversion:
    domain_text: str
    problem_text: str
    uncertainty_text: str
    entities: tuple[EntitySummary, ...]
    worlds: int
    dependent_atoms: int
    tracked_predicates: tuple[str, ...]
    sensing_actions: tuple[str, ...]

    def write(self, folder: str | Path) -> Path:
        """The three files into ``folder`` (made if missing)."""
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        (folder / "domain.pddl").write_text(self.domain_text)
        (folder / "problem.pddl").write_text(self.problem_text)
        (folder / "uncertainty.toml").write_text(self.uncertainty_text)
        return folder


def _all_tokens(expr: SExpr, out: set[str]) -> set[str]:
    if isinstance(expr, str):
        out.add(expr)
    else:
        for e in expr:
            _all_tokens(e, out)
    return out


def _fresh_variables(domain: ContingentDomain, *bases: str) -> list[str]:
    """Variable names no action of ``domain`` uses, one per base name."""
    used: set[str] = set()
    for action in domain.actions:
        used |= {p for p, _t in action.parameters}
        for part in (action.precondition, action.effect, *action.observe):
            if part is not None:
                _all_tokens(part, used)
    out = []
    for base in bases:
        name, i = base, 0
        while name in used:
            i += 1
            name = f"{base}{i}"
        out.append(name)
    return out


def _entity_name(component_atoms: tuple[Atom, ...]) -> str:
    """A readable name: the predicates and, for one predicate, each argument as shared by every
    atom of the part (``opened p2-*`` for p2-1 ... p2-5; ``*`` where nothing is shared)."""
    preds = sorted({a[0] for a in component_atoms})
    if len(preds) > 1 or len({len(a) for a in component_atoms}) > 1:
        return " ".join(preds)
    first = component_atoms[0]
    args = []
    for i in range(1, len(first)):
        values = {a[i] for a in component_atoms}
        args.append(first[i] if len(values) == 1 else os.path.commonprefix(sorted(values)) + "*")
    return " ".join([preds[0], *args])


def _unique(names: list[str]) -> list[str]:
    seen: dict[str, int] = {}
    out = []
    for name in names:
        seen[name] = seen.get(name, 0) + 1
        out.append(name if names.count(name) == 1 else f"{name} #{seen[name]}")
    return out


def _check_names(domain: ContingentDomain, translator: Translator) -> None:
    clash = sorted(translator.new_predicates() & set(domain.predicates))
    if clash:
        raise ConversionRefused(domain.path, f"predicate {clash[0]} is a name the converter needs for knowledge")
    for typ in (CANDIDATE_TYPE, ENTITY_TYPE):
        if typ in domain.parents or typ in domain.types:
            raise ConversionRefused(domain.path, f"type {typ} is a name the converter needs")


def _undeclared(domain: ContingentDomain, atoms) -> None:
    for atom in atoms:
        if atom[0] not in domain.predicates:
            raise ConversionRefused(domain.path, f"{atom_text(atom)}: predicate {atom[0]} is not declared in "
                                                 ":predicates")


def convert(domain_path: str | Path, problem_path: str | Path, max_candidates: int = MAX_CANDIDATES,
            max_repeated_effects: int = MAX_REPEATED_EFFECTS, origin: str | None = None) -> Conversion:
    """Convert one contingent problem; :class:`ConversionRefused` (one line, naming the file) if it
    uses what this project cannot express. ``origin`` names where the files come from in the
    converted files' header comments (default: their paths)."""
    domain = parse_domain(domain_path)
    problem = parse_problem(problem_path)
    belief: InitialBelief = initial_belief(problem, max_candidates)
    if not belief.components:
        raise ConversionRefused(problem.path, ":init: nothing is uncertain (no oneof, or or unknown fact that can "
                                              "differ between initial states)")
    components = [c.atoms for c in belief.components]
    _undeclared(domain, [a for comp in components for a in comp])
    dependence = analyse(domain, problem, components, belief.known, max_candidates,
                         [len(c.models) for c in belief.components])
    count, where = dependence.widest
    if count > max_repeated_effects:
        raise ConversionRefused(domain.path, f"{where}: its effects on hidden facts, repeated for every candidate, "
                                             f"are {count} conditional effects (more than {max_repeated_effects}); "
                                             "grounding them would take minutes")
    tracked = {atom[0] for atom in dependence.entity_of}
    changed = {(lit[1] if lit[0] == "not" else lit)[0]
               for action in domain.actions
               for _v, _c, lit in effect_literals(domain.path, action.effect, f"action {action.name}")}
    translator = Translator(domain, tracked, set(dependence.conditional), changed,
                            *_fresh_variables(domain, "?cand", "?part"))
    _check_names(domain, translator)

    # Entities: each the product of its components' models; candidate objects cand-E-K.
    entities: list[list[frozenset[Atom]]] = []
    summaries: list[EntitySummary] = []
    for e, members in enumerate(dependence.entities):
        models = [belief.components[m].models for m in members]
        cands = [frozenset().union(*choice) for choice in itertools.product(*models)]
        entities.append(cands)
        name = " & ".join(_entity_name(belief.components[m].atoms) for m in members)
        summaries.append(EntitySummary(name, len(cands), len(members), dependence.merged_by.get(e, "")))
    summaries = [EntitySummary(n, s.candidates, s.merged_from, s.merged_by)
                 for n, s in zip(_unique([s.name for s in summaries]), summaries)]
    names = [[f"cand-{e + 1}-{k + 1}" for k in range(len(c))] for e, c in enumerate(entities)]
    parts = [f"entity-{e + 1}" for e in range(len(entities))]
    in_entity: dict[Atom, int] = {}
    for e, members in enumerate(dependence.entities):
        for m in members:
            for atom in belief.components[m].atoms:
                in_entity[atom] = e

    # An action left with no effect observes only facts that are the same in every world, so it
    # tells nothing and does nothing; Fast Downward drops such actions, and so does the conversion.
    texts = {action.name: _action_text(translator, action, domain.path) for action in domain.actions}
    idle = tuple(name for name, text in texts.items() if text is None)
    actions = [text for text in texts.values() if text is not None]
    goal = translator.with_knowledge(problem.goal, ":goal", problem.path)
    has_empty = any(not cand for cands in entities for cand in cands)

    # Knowledge facts of :init, the same in every world.
    init_knowledge: list[Atom] = [(CANDIDATE_OF, c, parts[e]) for e, row in enumerate(names) for c in row]
    for atom, e in sorted(dependence.entity_of.items()):
        init_knowledge.append((depends(atom[0]), parts[e], *atom[1:]))
        for k, cand in enumerate(entities[e]):
            holds = atom in cand if atom in in_entity else atom in belief.known
            if holds:
                init_knowledge.append((given(atom[0]), names[e][k], *atom[1:]))

    source = [origin] if origin else _source_lines(domain_path, problem_path)
    domain_text = _domain_text(domain, translator, actions, has_empty, idle, source,
                               {t for _n, t in problem.objects})
    problem_text = _problem_text(domain, problem, belief, names, parts, init_knowledge, goal)
    uncertainty_text = _uncertainty_text(domain, problem, belief, summaries, entities, names, idle, source)
    worlds = 1
    for cands in entities:
        worlds *= len(cands)
    return Conversion(domain_text, problem_text, uncertainty_text, tuple(summaries), worlds,
                      len(dependence.entity_of), tuple(sorted(tracked)),
                      tuple(a.name for a in domain.actions if a.observe and a.name not in idle))


def _action_text(translator: Translator, action, path: Path) -> str | None:
    where = f"action {action.name}"
    flat = effect_literals(path, action.effect, where)
    pre = translator.with_knowledge(action.precondition, f"{where}: :precondition", path)
    extra = translator.candidate_effects(flat) + translator.sensing_effects(action, flat, path)
    effect: list[SExpr] = ["and"]
    if action.effect is not None:
        effect += action.effect[1:] if action.effect[0] == "and" else [action.effect]
    effect += extra
    if effect == ["and"]:
        return None
    params: list[str] = []
    for p, t in action.parameters:
        params += [p, "-", t]
    lines = [f"(:action {action.name}", f"  :parameters {format_sexpr(params)}"]
    if pre is not None:
        lines.append("  :precondition " + format_sexpr(pre, 18))
    lines.append("  :effect " + format_sexpr(effect, 12) + ")")
    return "\n".join(lines)


def _comment(lines: list[str], mark: str) -> str:
    return "".join(f"{mark} {line}".rstrip() + "\n" for line in lines)


def _source_lines(domain_path, problem_path) -> list[str]:
    return [f"Converted by `portal import contingent` from {Path(domain_path).as_posix()} and "
            f"{Path(problem_path).as_posix()}."]


def _domain_text(domain: ContingentDomain, translator: Translator, actions: list[str], has_empty: bool,
                 idle: tuple[str, ...], source: list[str], extra_types: set[str]) -> str:
    lines = source + [
        "Knowledge rule (docs/MODELLING.md, 'Contingent benchmarks'): a precondition or goal literal (P ...)",
        "on an uncertain predicate also needs (not (possibly-not-P ...)): no candidate left says otherwise.",
        "P-given is P in each candidate's worlds; a sensing action rules out the candidates it contradicts.",
    ]
    if idle:
        lines.append(f"Left out, as they do nothing and observe nothing that differs between worlds: "
                     f"{', '.join(idle)}.")
    # Types used but never declared (medpks030 names ILLNESS and STAIN only in :constants) are
    # declared, under object, as the planners that read the original take them.
    declared = set(domain.parents) | {"object"}
    used = {t for _n, t in domain.constants} | {t for params in domain.predicates.values() for _v, t in params}
    used |= {t for action in domain.actions for _p, t in action.parameters} | set(extra_types)
    types = [*domain.types, *sorted(used - declared), ENTITY_TYPE, CANDIDATE_TYPE]
    predicates = [[name, *sum(([v, "-", t] for v, t in params), [])] for name, params in domain.predicates.items()]
    predicates += translator.predicate_declarations(has_empty)
    parts: list[SExpr] = [["define", ["domain", domain.name]]]
    body: list[SExpr] = [[":requirements", *REQUIREMENTS], [":types", *types]]
    texts = [format_sexpr(b, 2) for b in body]
    if domain.constants:
        texts.append("(:constants\n" + "\n".join("    " + line for line in _typed_lines(domain.constants)) + ")")
    texts.append(format_sexpr([":predicates", *predicates], 2))
    texts += [f"(:derived {format_sexpr(head)}\n    {format_sexpr(formula, 4)})"
              for head, formula in translator.derived()]
    texts += [a.replace("\n", "\n  ") for a in actions]
    text = "(define (domain " + domain.name + ")\n" + "".join("  " + t + "\n\n" for t in texts)
    return _comment(lines, ";") + text.rstrip() + ")\n"


def _typed_lines(items: list[tuple[str, str]]) -> list[str]:
    """``a b - t`` lines, one group per type in order of first appearance, wrapped."""
    by_type: dict[str, list[str]] = {}
    for name, typ in items:
        by_type.setdefault(typ, []).append(name)
    return [line for typ, names in by_type.items() for line in _wrap([*names, "-", typ], 92)]


def _wrap(words: list[str], width: int) -> list[str]:
    lines, line = [], ""
    for word in words:
        if line and len(line) + 1 + len(word) > width:
            lines.append(line)
            line = word
        else:
            line = f"{line} {word}" if line else word
    return [*lines, line] if line else lines


def _problem_text(domain: ContingentDomain, problem: ContingentProblem, belief: InitialBelief,
                  names: list[list[str]], parts: list[str], init_knowledge: list[Atom], goal: SExpr | None) -> str:
    objects = list(problem.objects) + [(p, ENTITY_TYPE) for p in parts]
    objects += [(n, CANDIDATE_TYPE) for row in names for n in row]
    init = sorted(belief.known) + init_knowledge
    lines = [f"(define (problem {problem.name})", f"  (:domain {domain.name})", "  (:objects"]
    lines += ["    " + line for line in _typed_lines(objects)]
    lines[-1] += ")"
    lines.append("  (:init")
    lines += [f"    {atom_text(a)}" for a in init]
    lines[-1] += ")"
    lines.append("  " + format_sexpr([":goal", goal if goal is not None else ["and"]], 2) + ")")
    return "\n".join(lines) + "\n"


def _toml_string(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _uncertainty_text(domain: ContingentDomain, problem: ContingentProblem, belief: InitialBelief,
                      summaries: list[EntitySummary], entities: list[list[frozenset[Atom]]], names: list[list[str]],
                      idle: tuple[str, ...], source: list[str]) -> str:
    lines = source + [
        "One entity per independent part of :init (oneof, or and unknown facts tied by shared constraints),",
        "uniform over its candidates: the format gives no probabilities. A candidate in which none of the",
        "part's facts holds is written as the one fact (chosen CANDIDATE).",
    ]
    out = [_comment(lines, "#")]
    for summary, cands, row in zip(summaries, entities, names):
        out.append("[[entity]]")
        out.append(f"name = {_toml_string(summary.name)}")
        if summary.merged_by:
            out.append(f"# {summary.merged_from} parts merged: {summary.merged_by}")
        out.append("candidates = [")
        p = repr(1.0 / len(cands))
        for cand, name in zip(cands, row):
            facts = sorted(cand) if cand else [("chosen", name)]
            out.append("  { facts = [" + ", ".join(_toml_string(atom_text(a)) for a in facts) + f"], p = {p} }},")
        out.append("]")
        out.append("")
    sensing = [a for a in domain.actions if a.observe and a.name not in idle]
    for action in sensing:
        out.append("[[observe]]")
        out.append(f"action = {_toml_string(action.name)}")
        out.append("reveals = [" + ", ".join(_toml_string(format_sexpr(a, 0, 10**9)) for a in action.observe) + "]")
        out.append("")
    subgoals = _subgoals(domain, problem, belief)
    out.append("# POMCP's reward shaping (the paper's): the goal's facts, and the sensing actions.")
    out.append("[shaping]")
    out.append("subgoals = [" + ", ".join(_toml_string(atom_text(a)) for a in subgoals) + "]")
    out.append("sense_actions = [" + ", ".join(_toml_string(a.name) for a in sensing) + "]")
    return "\n".join(out) + "\n"


def _subgoals(domain: ContingentDomain, problem: ContingentProblem, belief: InitialBelief) -> list[Atom]:
    changed = {(lit[1] if lit[0] == "not" else lit)[0]
               for action in domain.actions
               for _v, _c, lit in effect_literals(domain.path, action.effect, f"action {action.name}")}
    uncertain = {a for comp in belief.components for a in comp.atoms}
    out = []
    for part in ([problem.goal] if problem.goal[0] != "and" else problem.goal[1:]):
        if isinstance(part, list) and part and part[0] in changed and all(isinstance(x, str) for x in part):
            atom = tuple(part)
            if atom not in belief.known and atom not in uncertain:
                out.append(atom)
    return out

