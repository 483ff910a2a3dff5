"""A problem from its source: a built-in scenario by its generator settings, or the three files'
texts as a client sent them, with literals that override ``:init`` (where the robot really is,
what it holds). Workers and the service build the problem of a task from this.

An override ``"robot-at c3"`` adds the fact to ``:init``; ``"not robot-at h0"`` removes it (it
must be there). The result is named by the content hash of the files as given plus the
overrides (:func:`portal_service.model.problem.content_hash`), not of the rewritten file.
"""

from __future__ import annotations

import re
import tempfile
from pathlib import Path
from typing import Protocol, Sequence

from portal_service.errors import ProblemError
from portal_service.model.problem import Problem, ProblemFiles, content_hash

from . import BUILTINS, builtin_files


class Source(Protocol):
    """What :func:`load` reads (``transport.messages.ProblemSource`` has these fields)."""

    kind: str
    name: str
    locations: int
    variance: str
    seed: int
    domain: str
    problem: str
    uncertainty: str
    init: Sequence[str]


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


def _given_files(source: Source, folder: Path) -> ProblemFiles:
    if source.kind == "builtin":
        if source.name not in BUILTINS:
            raise ProblemError(source.name, f"unknown built-in scenario (choose from {', '.join(BUILTINS)})")
        return builtin_files(source.name, source.locations, source.variance, source.seed)
    if source.kind != "inline":
        raise ProblemError(source.name or "<source>", f"unknown source kind {source.kind!r}")
    for name, text in (("domain.pddl", source.domain), ("problem.pddl", source.problem),
                       ("uncertainty.toml", source.uncertainty)):
        (folder / name).write_text(text, encoding="utf-8")
    files = ProblemFiles.folder(folder)
    return ProblemFiles(files.domain, files.problem, files.uncertainty, files.uncertainty_text, None,
                        source.name or "<inline>")


def task_hash(source: Source) -> str:
    """The content hash :func:`load` names the source's problem by (without building it)."""
    with tempfile.TemporaryDirectory(prefix="portal-source-") as tmp:
        files = _given_files(source, Path(tmp))
        return content_hash(Path(files.domain).read_bytes(), Path(files.problem).read_bytes(),
                            files.uncertainty_text.encode(), tuple(source.init))


def load(source: Source) -> Problem:
    """The problem of a source. Raises :class:`ProblemError` if it is not a valid problem.

    Inline texts and overridden ``:init`` sections are written to a temporary folder that lives
    as long as the problem (Fast Downward reads the files when it translates)."""
    tmp = tempfile.TemporaryDirectory(prefix="portal-source-")
    folder = Path(tmp.name)
    try:
        files = _given_files(source, folder)
        if source.init:
            given = Path(files.problem).read_bytes()
            key = content_hash(Path(files.domain).read_bytes(), given, files.uncertainty_text.encode(),
                               tuple(source.init))
            derived = folder / "problem-init.pddl"
            derived.write_text(override_init(given.decode("utf-8", errors="replace"), source.init,
                                             str(files.problem)), encoding="utf-8")
            files = ProblemFiles(files.domain, derived, files.uncertainty, files.uncertainty_text, files.layout,
                                 files.label, content_id=key)
        problem = Problem(files)
    except BaseException:
        tmp.cleanup()
        raise
    problem._source_folder = tmp  # kept alive with the problem; removed when it is collected
    return problem
