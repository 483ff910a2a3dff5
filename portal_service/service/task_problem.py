"""The problem a submitted task names, as a ``ProblemSource`` (a built-in with its generator
settings, or the three files inline, plus literals overriding ``:init``), built the way every
worker builds it (``scenarios.sources.load``), so the content hash that names the task's jobs
is the same on both sides.

An override is ``robot-at kitchen`` (the fact replaces the ``:init`` facts of its mutex groups and
is added: ``scenarios/sources.override_init``) or ``not robot-at start`` (it is removed); the
PDDL forms ``(robot-at kitchen)`` and ``(not (robot-at start))`` are taken too.
"""

from __future__ import annotations

from portal_service.model.problem import Problem
from portal_service.scenarios import sources
from portal_service.transport import messages as m
from portal_service.transport.task_messages import TaskSubmit


def literal(text: str) -> str:
    """``(not (p a))`` -> ``not p a``; ``(p a)`` -> ``p a``; the plain form as it is."""
    words = text.replace("(", " ").replace(")", " ").split()
    return " ".join(words)


def source_of_submit(submit: TaskSubmit) -> m.ProblemSource:
    """The task's ProblemSource; MessageError if it breaks a ProblemSource rule."""
    init = tuple(literal(f) for f in submit.init)
    if submit.problem:
        return m.ProblemSource(kind="builtin", name=submit.problem, locations=submit.locations or 4,
                               variance=submit.variance or "low", seed=submit.problem_seed, domain="", problem="",
                               uncertainty="", init=init)
    return m.ProblemSource(kind="inline", name="", locations=0, variance="low", seed=0, domain=submit.domain,
                           problem=submit.problem_text, uncertainty=submit.uncertainty, init=init)


def load_task_problem(submit: TaskSubmit) -> tuple[Problem, dict, m.ProblemSource]:
    """The task's problem, how its recording names it, and its source (for the workers);
    raises ProblemError, MessageError or ValueError."""
    source = source_of_submit(submit)
    problem = sources.load(source)
    if source.kind == "builtin":
        spec = {"problem": source.name, "locations": source.locations, "variance": source.variance,
                "seed": source.seed, "init": list(source.init)}
    else:  # the recording does not hold the files: replay cannot rebuild it
        spec = {"problem": "<inline>", "content_hash": problem.problem_id, "inline": True,
                "init": list(source.init)}
    return problem, spec, source
