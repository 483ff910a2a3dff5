"""Literals that override a problem's ``:init`` (where the robot really is, what it holds), applied
to its problem.pddl text: :func:`override_init`, which :meth:`.reference.ProblemRef.load` uses.

An override ``"robot-at c3"`` adds the fact to ``:init``; ``"not robot-at h0"`` removes it (it
must be there). The result is named by the content hash of the files as given plus the
overrides (:func:`portal_service.model.problem.content_hash`), not of the rewritten file.
"""

from __future__ import annotations

import re
from typing import Sequence

from portal_service.errors import ProblemError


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


def override_init(problem_text: str, init: Sequence[str], where: str = "problem.pddl") -> str:
    """``problem_text`` with the literals of ``init`` applied to its ``:init``."""
    text = re.sub(r";[^\n]*", "", problem_text)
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
    facts = [" ".join(item[1:-1].lower().split()) for item in items]
    for literal in init:
        words = literal.lower().split()
        if words and words[0] == "not":
            fact = " ".join(words[1:])
            if fact not in facts:
                raise ProblemError(where, f"init override {literal!r}: {fact!r} is not in :init")
            facts = [f for f in facts if f != fact]
        elif " ".join(words) not in facts:
            facts.append(" ".join(words))
    lines = "\n".join(f"    ({f})" for f in facts)
    return f"{text[:start]}(:init\n{lines})\n{text[end:]}"
