"""The child process that parses and grounds a problem under a memory and CPU limit and says
how large it is: ``python -m portal_service.admission.load_child`` (started by
:mod:`portal_service.admission.loading`, never by hand).

It reads one JSON request on stdin, ``{"source": {...}, "memory_bytes": N, "cpu_seconds": S}``,
sets its limits before it imports the model, builds the problem exactly as the parent will
(``scenarios.sources.load`` for a built-in or inline source, ``scenarios.load`` for a folder)
and writes one JSON line on stdout: ``{"ok": true, "sizes": {...}}``, or ``{"ok": false,
"kind": "problem" | "memory" | "internal", "path", "message"}``. Anything else it would print
goes to stderr.
"""

from __future__ import annotations

import json
import os
import resource
import sys
import time


def _limit(kind: int, value: int) -> None:
    _soft, hard = resource.getrlimit(kind)
    if hard != resource.RLIM_INFINITY:
        value = min(value, hard)
    resource.setrlimit(kind, (value, hard))


def _build(source: dict):
    from portal_service import scenarios
    from portal_service.scenarios import sources

    if source["kind"] == "folder":
        return scenarios.load(source["name"], int(source["locations"]), str(source["variance"]), int(source["seed"]))
    return sources.load(_Source(**source))


class _Source:
    """A ``scenarios.sources.Source`` from the request's fields."""

    def __init__(self, kind, name, locations, variance, seed, domain, problem, uncertainty, init):
        self.kind, self.name, self.locations, self.variance, self.seed = kind, name, locations, variance, seed
        self.domain, self.problem, self.uncertainty, self.init = domain, problem, uncertainty, tuple(init)


def main() -> int:
    request = json.loads(sys.stdin.read())
    _limit(resource.RLIMIT_AS, int(request["memory_bytes"]))
    _limit(resource.RLIMIT_CPU, int(request["cpu_seconds"]))
    out = os.fdopen(os.dup(sys.stdout.fileno()), "w")
    os.dup2(sys.stderr.fileno(), sys.stdout.fileno())
    started = time.perf_counter()
    try:
        from portal_service.admission.sizes import sizes_of
        from portal_service.errors import ProblemError

        try:
            problem = _build(request["source"])
            reply = {"ok": True, "sizes": sizes_of(problem, time.perf_counter() - started).fields()}
        except ProblemError as exc:
            reply = {"ok": False, "kind": "problem", "path": exc.path, "message": exc.message}
    except MemoryError:
        reply = {"ok": False, "kind": "memory", "path": "", "message": "out of memory"}
    except Exception as exc:  # any other failure is reported as one line, never a traceback
        import traceback

        traceback.print_exc()
        reply = {"ok": False, "kind": "internal", "path": "", "message": f"{type(exc).__name__}: {exc}"}
    out.write(json.dumps(reply) + "\n")
    out.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main())
