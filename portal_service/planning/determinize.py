"""Determinize: a particle (a complete world state) as a classical planning problem.

A particle already holds everything: where the hidden entities are in that world, and what the
robot holds and has sensed so far. Determinizing it means using it as the initial state.

Two forms of the same determinized problem:

- :func:`pddl_problem_text`: problem.pddl with its :init replaced (static facts + the state's basic
  atoms), for the full ``fast-downward.py`` driver;
- :class:`SasTemplate`: the task translated to SAS+ *once*, from the union initial state; a job
  swaps in the particle's initial state and runs only the search. Derived variables keep the
  translator's default there: the search derives them itself.
"""

from __future__ import annotations

import contextlib
import io
import re
from dataclasses import dataclass
from pathlib import Path

from fast_downward.translate import normalize
from fast_downward.translate import main as fd_translate

from portal_service.errors import PlannerError
from portal_service.model.grounding import (
    load_fd_task,
    parse_atom,
    prepare_union_task,
    set_translator_options,
)
from portal_service.model.problem import Problem


class FastPathUnavailable(Exception):
    """The SAS template cannot express this state (it violates a mutex the translator found)."""


def _sections(text: str) -> list[tuple[int, int]]:
    """(start, end) of each top-level list inside the problem's ``(define ...)``."""
    out, depth, start = [], 0, 0
    for i, ch in enumerate(text):
        if ch == "(":
            depth += 1
            if depth == 2:
                start = i
        elif ch == ")":
            if depth == 2:
                out.append((start, i + 1))
            depth -= 1
    return out


def _top_level(body: str) -> list[str]:
    """The top-level lists of ``body`` (the inside of a section)."""
    out, depth, start = [], 0, 0
    for i, ch in enumerate(body):
        if ch == "(":
            if depth == 0:
                start = i
            depth += 1
        elif ch == ")":
            depth -= 1
            if depth == 0:
                out.append(body[start:i + 1])
    return out


def pddl_problem_text(problem: Problem, state: int) -> str:
    """problem.pddl with its ``:init`` replaced by the state's basic atoms (derived atoms are the
    domain's to compute) and the static facts; objects, numeric assignments (action costs), the
    goal and the metric are kept as the user wrote them."""
    task = problem.task
    text = re.sub(r";[^\n]*", "", Path(problem.files.problem).read_text(encoding="latin-1"))
    facts = sorted(task.static_facts) + task.atoms_of(state & ~task.derived_mask)
    for start, end in _sections(text):
        head = text[start + 1:end - 1].lstrip()
        if head[:5].lower() == ":init":
            numeric = [item for item in _top_level(head[5:]) if re.match(r"\(\s*=", item)]
            init = "\n".join(f"    {f}" for f in [*numeric, *facts])
            return f"{text[:start]}(:init\n{init})\n{text[end:]}"
    raise PlannerError(f"{problem.files.problem}: no :init section to replace")


def translate_quietly(task, domain_path, problem_path):
    """Fast Downward's translation of ``task`` (normalised in place) to SAS+, with its chatter on
    stdout and stderr swallowed. The translator's own exceptions propagate: it signals trouble
    with assorted types, so each caller says in its own terms what could not be translated."""
    set_translator_options(domain_path, problem_path)
    sink = io.StringIO()
    with contextlib.redirect_stdout(sink), contextlib.redirect_stderr(sink):
        normalize.normalize(task)
        return fd_translate.pddl_to_sas(task)


def _sas_value_atom(value_name: str) -> tuple[bool, str] | None:
    """'Atom at(cup, t1)' -> (True, '(at cup t1)'); 'NegatedAtom ...' -> (False, ...); else None."""
    if value_name.startswith("Atom "):
        positive, body = True, value_name[5:]
    elif value_name.startswith("NegatedAtom "):
        positive, body = False, value_name[12:]
    else:
        return None
    pred, _, rest = body.partition("(")
    args = [a.strip() for a in rest.rstrip(")").split(",") if a.strip()]
    return positive, "(" + " ".join([pred, *args]) + ")"


@dataclass
class _Variable:
    atoms: list[tuple[int, int]]  # (atom bit, value) for the values that are positive atoms
    default: int | None  # the value when none of those atoms holds ("<none of those>" / negated)


class SasTemplate:
    """The SAS+ task of a problem, translated once, with a replaceable initial state."""

    def __init__(self, problem: Problem):
        files = problem.files
        union = [f for e in problem.uncertainty.entities for c in e.candidates for f in c.facts]
        preds = sorted({parse_atom(f)[0] for f in union})
        task = load_fd_task(files.domain, files.problem)
        prepare_union_task(task, union, preds)
        try:
            sas_task = translate_quietly(task, files.domain, files.problem)
        except Exception as exc:  # the translator signals trouble with assorted exception types
            raise PlannerError(f"translating {files.domain} failed: {type(exc).__name__}: {exc}") from exc
        out = io.StringIO()
        sas_task.output(out)
        text = out.getvalue()
        start = text.index("begin_state\n")
        end = text.index("end_state\n", start)
        self.prefix = text[:start]
        self.suffix = text[end + len("end_state\n"):]
        atom_index = problem.task.atom_index
        self.variables: list[_Variable] = []
        layers = sas_task.variables.axiom_layers
        for var, names in enumerate(sas_task.variables.value_names):
            if layers[var] >= 0:
                # A derived variable: the search recomputes it from the basic ones, starting
                # from the default value the translator put in the initial state.
                self.variables.append(_Variable([], sas_task.init.values[var]))
                continue
            atoms, default = [], None
            for value, name in enumerate(names):
                parsed = _sas_value_atom(name)
                if parsed is None:
                    default = value  # "<none of those>"
                    continue
                positive, atom = parsed
                if not positive:
                    default = value
                    continue
                if atom not in atom_index:
                    raise PlannerError(f"SAS+ value {name!r} names no ground atom of the task")
                atoms.append((atom_index[atom], value))
            self.variables.append(_Variable(atoms, default))
        self.operator_count = len(sas_task.operators)
        self.has_conditional_effects = any(cond for op in sas_task.operators for _var, _pre, _post, cond in op.pre_post)
        self.has_axioms = bool(sas_task.axioms)

    def initial_state_section(self, state: int) -> str:
        values = []
        for var in self.variables:
            chosen = None
            for bit, value in var.atoms:
                if state >> bit & 1:
                    if chosen is not None:
                        raise FastPathUnavailable("state makes two values of one SAS+ variable true")
                    chosen = value
            if chosen is None:
                if var.default is None:
                    raise FastPathUnavailable("state makes no value of a SAS+ variable true")
                chosen = var.default
            values.append(str(chosen))
        return "begin_state\n" + "\n".join(values) + "\nend_state\n"

    def sas_text(self, state: int) -> str:
        return self.prefix + self.initial_state_section(state) + self.suffix

