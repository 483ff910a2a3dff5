"""The problem a submitted task names: a built-in with its generator settings, or the three
files inline, with facts that override ``:init`` (where the robot really is, what it holds).

An override replaces every ``:init`` fact of its predicate: ``(robot-at kitchen)`` says where
the robot is, whatever ``:init`` said. A task with overrides or inline files is written as a
folder under serve's working directory, named by the content hash of what was given, so the
problem's own content hash (``problem_id``) covers the overrides and a restarted serve finds
the same files again.
"""

from __future__ import annotations

import hashlib
import re
from pathlib import Path

from portal_service import scenarios
from portal_service.errors import ProblemError
from portal_service.model.grounding import parse_atom
from portal_service.model.problem import Problem, ProblemFiles
from portal_service.transport.task_messages import TaskSubmit

_INIT = re.compile(r"\(\s*:init\b", re.IGNORECASE)


def _groups(text: str, start: int) -> tuple[list[str], int]:
    """The parenthesised groups between ``start`` and the paren closing the enclosing group."""
    out, depth, begin, i = [], 0, None, start
    while i < len(text):
        ch = text[i]
        if ch == ";":  # a comment to the end of the line
            i = text.find("\n", i)
            if i < 0:
                break
            continue
        if ch == "(":
            if depth == 0:
                begin = i
            depth += 1
        elif ch == ")":
            if depth == 0:
                return out, i
            depth -= 1
            if depth == 0:
                out.append(text[begin:i + 1])
        i += 1
    raise ValueError("unbalanced parentheses in :init")


def override_init(problem_text: str, facts: tuple[str, ...]) -> str:
    """``problem_text`` with ``facts`` in its ``:init``, replacing the facts of their predicates."""
    match = _INIT.search(problem_text)
    if match is None:
        raise ValueError("problem.pddl has no :init")
    groups, end = _groups(problem_text, match.end())
    preds = {parse_atom(f)[0] for f in facts}
    kept = [g for g in groups if " ".join(g[1:-1].split()[:1]).lower() not in preds]
    body = "\n    ".join(kept + [" ".join(f.split()) for f in facts])
    return problem_text[:match.start()] + "(:init\n    " + body + ")" + problem_text[end + 1:]


def submit_hash(submit: TaskSubmit) -> str:
    """The content hash of a task's problem as given: the three files (or the built-in's name
    and generator settings) and the init overrides."""
    digest = hashlib.sha256()
    for part in (submit.problem, str(submit.locations), submit.variance, str(submit.problem_seed), submit.domain,
                 submit.problem_text, submit.uncertainty, *submit.init):
        digest.update(hashlib.sha256(part.encode()).digest())
    return digest.hexdigest()[:16]


def load_task_problem(submit: TaskSubmit, workdir: Path) -> tuple[Problem, dict]:
    """The task's problem and how a recording names it; raises ProblemError or ValueError."""
    locations = submit.locations or 4
    variance = submit.variance or "low"
    if submit.problem:
        files = scenarios.problem_files(submit.problem, locations, variance, submit.problem_seed) \
            if submit.problem in scenarios.BUILTINS else None
        if files is None:
            raise ProblemError(submit.problem, "not a built-in scenario (send a folder's three files inline)")
        if not submit.init:
            problem = Problem(files)
            return problem, scenarios.problem_spec(submit.problem, locations, variance, problem) | \
                {"seed": submit.problem_seed}
        texts = (Path(files.domain).read_text(), Path(files.problem).read_text(), files.uncertainty_text)
        layout = Path(files.layout).read_text() if files.layout is not None else None
    else:
        texts = (submit.domain, submit.problem_text, submit.uncertainty)
        layout = None
    folder = workdir / f"task-{submit_hash(submit)}"
    folder.mkdir(parents=True, exist_ok=True)
    problem_text = override_init(texts[1], submit.init) if submit.init else texts[1]
    for name, text in (("domain.pddl", texts[0]), ("problem.pddl", problem_text), ("uncertainty.toml", texts[2])):
        (folder / name).write_text(text)
    if layout is not None:
        (folder / "scenario.toml").write_text(layout)
    problem = Problem(ProblemFiles.folder(folder))
    return problem, {"problem": str(folder.resolve()), "content_hash": problem.problem_id}
