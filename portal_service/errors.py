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


class LimitError(PortalError, ValueError):
    """A request is over one of the declared limits (``portal_service/limits.py``).

    ``limit`` names the limit (a field of ``Limits``, or a solver setting); ``path`` the file at
    fault when there is one; ``str(err)`` is one line: ``[path: ]what is over which limit``. A
    ValueError too, so code that refuses bad values refuses these with them.
    """

    def __init__(self, limit: str, message: str, path: str | None = None):
        self.limit = limit
        self.path = None if path is None else str(path)
        self.message = " ".join(str(message).split())
        super().__init__(f"{self.path}: {self.message}" if self.path else self.message)


class PlannerError(PortalError):
    """Fast Downward could not be run at all (not: it found no plan, which is a result)."""


class BeliefError(PortalError, RuntimeError):
    """No world is consistent with the history (the observations contradict the model)."""


class PartError(PortalError):
    """A part that ``portal up`` started exited, or hung, before it was ready.

    ``code`` is its exit code (None if it hung); ``str(err)`` is one line naming the part, what
    happened, the last line it wrote to its log, and the log.
    """

    def __init__(self, message: str, code: int | None):
        self.code = code
        super().__init__(" ".join(message.split()))
