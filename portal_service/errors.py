"""Typed errors. Library code raises these; only the CLI turns them into messages and exit codes."""

from __future__ import annotations


class PortalError(Exception):
    """Base class of every error the project raises on purpose."""


class ProblemError(PortalError):
    """A user's problem folder (domain, problem, uncertainty file) is invalid.

    ``path`` names the file at fault; ``str(err)`` is one line: ``path: what is wrong``.
    """

    def __init__(self, path: str, message: str):
        self.path = str(path)
        self.message = " ".join(str(message).split())  # always one line
        super().__init__(f"{self.path}: {self.message}")


class PlannerError(PortalError):
    """Fast Downward could not be run at all (not: it found no plan, which is a result)."""


class BeliefError(PortalError, RuntimeError):
    """No world is consistent with the history (the observations contradict the model)."""
