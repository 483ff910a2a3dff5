"""Literals that override a problem's ``:init`` (where the robot really is, what it holds), applied
to its problem.pddl text: :func:`override_init`, which :meth:`.reference.ProblemRef.load` uses.

An override ``"robot-at c3"`` (or ``"(robot-at c3)"``) states a fact: it replaces every fact of
``:init`` that shares a mutex group with it (the translator's, ``model/mutex_groups.py``: the
robot's other cell, ``hand-empty`` for ``holding``, an item's cell for its ``holding``) and is
added; ``"not robot-at h0"`` removes a fact that ``:init`` has. An override is refused that
would leave a mutex group with two true facts (two cells for the robot), or that touches what
the uncertainty file leaves open. A fact in no mutex group (a static one) is only added. The
result is named by the content hash of the files as given plus the overrides
(:func:`portal_service.model.problem.content_hash`), not of the rewritten file.
"""

from __future__ import annotations

import re
from typing import Sequence

from portal_service.errors import ProblemError
from portal_service.model.mutex_groups import MutexGroups, atom_words, facts_in


def _init_span(text: str) -> tuple[int, int]:
    """Start and end (exclusive) of the ``(:init ...)`` section of a problem text."""
    match = re.search(r"\(\s*:init\b", text, flags=re.IGNORECASE)
    if match is None:
        raise ValueError("no :init section")
    depth = 0
    for i in range(match.start(), len(text)):
        if text[i] == "(":
            depth += 1
        elif text[i] == ")":
            depth -= 1
            if depth == 0:
                return match.start(), i + 1
    raise ValueError("unbalanced parentheses in :init")


def _init_facts(text: str, where: str) -> tuple[int, int, list[str]]:
    """The ``:init`` span of a problem text (comments removed) and its facts, ``"p a b"`` each."""
    try:
        start, end = _init_span(text)
    except ValueError as exc:
        raise ProblemError(where, str(exc)) from None
    body = text[start:end - 1]
    body = body[re.match(r"\(\s*:init", body, flags=re.IGNORECASE).end():]
    items, depth, begin = [], 0, 0
    for i, ch in enumerate(body):
        if ch == "(":
            begin = i if depth == 0 else begin
            depth += 1
        elif ch == ")":
            depth -= 1
            if depth == 0:
                items.append(body[begin:i + 1])
    return start, end, [" ".join(item[1:-1].lower().split()) for item in items]


def _literal(text: str) -> tuple[bool, str]:
    """``"robot-at c3"``, ``"(robot-at c3)"`` -> (True, "robot-at c3"); ``"not robot-at h0"``,
    ``"(not (robot-at h0))"`` -> (False, "robot-at h0")."""
    words = text.replace("(", " ").replace(")", " ").lower().split()
    if words and words[0] == "not":
        return False, " ".join(words[1:])
    return True, " ".join(words)


def override_init(problem_text: str, init: Sequence[str], where: str = "problem.pddl",
                  groups: MutexGroups | None = None, uncertain: Sequence[str] = ()) -> str:
    """``problem_text`` with the literals of ``init`` applied to its ``:init`` (see the module
    docstring): a fact replaces the facts of its mutex groups (``groups``, the translator's)
    and is added; ``not`` a fact removes it. ProblemError, naming ``where``, for a literal that
    names no fact, a ``not`` whose fact is not in ``:init``, a fact and its negation, two facts
    of one mutex group, or a fact of a group that holds a candidate fact of an uncertain entity
    (``uncertain``, as ``"(at cup t1)"`` or ``"at cup t1"``)."""
    text = re.sub(r";[^\n]*", "", problem_text)
    start, end, facts = _init_facts(text, where)
    given = set(facts)
    candidates = list(dict.fromkeys(_literal(fact)[1] for fact in uncertain))  # in the file's order
    positive: list[str] = []
    negative: list[str] = []
    for literal in init:
        sign, fact = _literal(literal)
        if not fact:
            raise ProblemError(where, f"init override {literal!r}: names no fact")
        if fact in candidates:
            raise ProblemError(where, f"init override {literal!r}: ({fact}) is a candidate of an uncertain entity; "
                                      "what the uncertainty file leaves open cannot be stated in :init")
        (positive if sign else negative).append(fact)
    for fact in sorted(set(positive) & set(negative)):
        raise ProblemError(where, f"init overrides ({fact}) and (not ({fact})) contradict each other")
    for fact in negative:
        if fact not in given:
            raise ProblemError(where, f"init override 'not {fact}': {fact!r} is not in :init")
    owner: dict = {}  # a mutex group -> the positive fact that is now its true one
    for fact in dict.fromkeys(positive):
        for group in (groups.groups_of(*atom_words(fact)) if groups else ()):
            other = owner.setdefault(group, fact)
            if other != fact:
                raise ProblemError(where, f"init overrides ({other}) and ({fact}) are both in the mutex group "
                                          f"{groups.describe(group)}: at most one of its facts can be true")
            clash = facts_in(groups, group, candidates)
            if clash:
                raise ProblemError(where, f"init override ({fact}) is in the mutex group {groups.describe(group)} with "
                                          f"({clash[0]}), a candidate of an uncertain entity: a world would make two "
                                          "of its facts true")
            facts = [f for f in facts if f == fact or not groups.in_group(group, *atom_words(f))]
        if fact not in facts:
            facts.append(fact)
    facts = [f for f in facts if f not in negative]
    lines = "\n".join(f"    ({f})" for f in facts)
    return f"{text[:start]}(:init\n{lines})\n{text[end:]}"
