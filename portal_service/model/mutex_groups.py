"""The mutex groups Fast Downward's translator proves for a domain: sets of atoms of which at
most one is true in any state reachable from an initial state where at most one is.

They come from its invariant synthesis (``translate/invariant_finder.py``): an invariant is a
set of predicates with their arguments split into parameters and at most one *counted*
position, e.g. ``{(robot-at ?X)}`` (no parameter: the robot is in one cell) or ``{(at ?i ?X),
(holding ?i)}`` (one group per item ``?i``: it lies in one cell or is held). Each binding of the
parameters is one group; a ground atom belongs to one group of each invariant that mentions
its predicate. The synthesis reads the domain's actions only, not the initial state, so the
groups hold for whatever ``:init`` an override writes, as long as it puts at most one true
fact in each: that is what ``scenarios/sources.override_init`` keeps.
"""

from __future__ import annotations

import contextlib
import io
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Sequence

from fast_downward.translate import invariant_finder, normalize
from fast_downward.translate.invariants import COUNTED

from portal_service.errors import ProblemError
from portal_service.model.grounding import load_fd_task, set_translator_options


@dataclass(frozen=True)
class Invariant:
    """One invariant: per predicate, each argument position's parameter index or ``COUNTED``."""

    parts: tuple[tuple[str, tuple[int, ...]], ...]

    def parameters(self, predicate: str, args: Sequence[str]) -> tuple[str, ...] | None:
        """The binding of this invariant's parameters that puts the atom in a group, or None if
        the invariant does not mention its predicate."""
        for name, positions in self.parts:
            if name == predicate and len(positions) == len(args):
                binding = {index: arg for index, arg in zip(positions, args) if index != COUNTED}
                return tuple(binding[i] for i in sorted(binding))
        return None

    def pattern(self, binding: Sequence[str]) -> str:
        """The group of ``binding`` as the atoms it holds, ``?X`` for the counted argument."""
        atoms = []
        for name, positions in self.parts:
            args = ["?X" if index == COUNTED else binding[index] for index in positions]
            atoms.append("(" + " ".join((name, *args)) + ")")
        return "{" + ", ".join(atoms) + "}"


@dataclass(frozen=True)
class MutexGroups:
    """The invariants of one domain; a group is ``(invariant index, parameter binding)``."""

    invariants: tuple[Invariant, ...]

    def groups_of(self, predicate: str, args: Sequence[str]) -> list[tuple[int, tuple[str, ...]]]:
        """Every group the ground atom ``(predicate args...)`` belongs to."""
        out = []
        for index, invariant in enumerate(self.invariants):
            binding = invariant.parameters(predicate, args)
            if binding is not None:
                out.append((index, binding))
        return out

    def in_group(self, group: tuple[int, tuple[str, ...]], predicate: str, args: Sequence[str]) -> bool:
        index, binding = group
        return self.invariants[index].parameters(predicate, args) == binding

    def describe(self, group: tuple[int, tuple[str, ...]]) -> str:
        index, binding = group
        return self.invariants[index].pattern(binding)


def mutex_groups(domain_path: str | Path, problem_path: str | Path) -> MutexGroups:
    """The translator's invariants of a domain (the problem names the objects); ProblemError if
    the files do not parse."""
    task = load_fd_task(domain_path, problem_path)
    set_translator_options(domain_path, problem_path)
    sink = io.StringIO()
    try:
        with contextlib.redirect_stdout(sink), contextlib.redirect_stderr(sink):
            normalize.normalize(task)
            found = list(invariant_finder.find_invariants(task, None))
    except (AssertionError, KeyError, ValueError, TypeError, AttributeError) as exc:
        raise ProblemError(domain_path, f"the translator could not analyse it: {type(exc).__name__}: {exc}") from None
    invariants = []
    for invariant in found:
        parts = tuple(sorted((part.predicate, tuple(part.args)) for part in invariant.parts))
        invariants.append(Invariant(parts))
    return MutexGroups(tuple(sorted(set(invariants), key=lambda inv: inv.parts)))


def atom_words(text: str) -> tuple[str, tuple[str, ...]]:
    """``"(robot-at kitchen)"`` or ``"robot-at kitchen"`` -> ``("robot-at", ("kitchen",))``."""
    words = text.replace("(", " ").replace(")", " ").lower().split()
    return words[0], tuple(words[1:])


def facts_in(groups: MutexGroups, group, facts: Iterable[str]) -> list[str]:
    """The facts (plain ``"p a b"`` texts) that are in ``group``."""
    return [fact for fact in facts if groups.in_group(group, *atom_words(fact))]
