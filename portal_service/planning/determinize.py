"""Determinize: a particle (a complete world state) as a classical planning problem.

A particle already holds everything: where the hidden entities are in that world, and what the
robot holds and has sensed so far. Determinizing it means using it as the initial state.

Two forms of the same determinized problem:

- :func:`pddl_problem_text`: a PDDL problem file (static facts + the state's atoms), for the
  full ``fast-downward.py`` driver;
- :class:`SasTemplate`: the task translated to SAS+ *once*, from the union initial state; a job
  swaps in the particle's initial state and runs only the search.
"""

from __future__ import annotations

import contextlib
import io
from dataclasses import dataclass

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


def pddl_problem_text(problem: Problem, state: int, name: str = "determinized") -> str:
    task = problem.task
    facts = sorted(task.static_facts) + task.atoms_of(state)
    objects = "\n".join(f"    {obj} - {typ}" for obj, typ in sorted(task.objects.items()))
    init = "\n".join(f"    {f}" for f in facts)
    goal = [f"      {task.atoms[i]}" for i in range(task.n_atoms) if task.goal_pos >> i & 1]
    goal += [f"      (not {task.atoms[i]})" for i in range(task.n_atoms) if task.goal_neg >> i & 1]
    goal_text = "\n".join(goal)
    return (f"(define (problem {name})\n  (:domain {task.domain_name})\n  (:objects\n{objects})\n"
            f"  (:init\n{init})\n  (:goal (and\n{goal_text})))\n")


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
        set_translator_options(files.domain, files.problem)
        sink = io.StringIO()
        try:
            with contextlib.redirect_stdout(sink), contextlib.redirect_stderr(sink):
                normalize.normalize(task)
                sas_task = fd_translate.pddl_to_sas(task)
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
        for names in sas_task.variables.value_names:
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

