"""The child process that parses and grounds a problem under a memory and CPU limit and says
how large it is: ``python -m portal_service.admission.load_child`` (started by
:mod:`portal_service.admission.loading`, never by hand).

It reads one JSON request on stdin, ``{"problem": {...}, "memory_bytes": N, "cpu_seconds": S}``
(the problem a :class:`~portal_service.scenarios.reference.ProblemRef`'s fields), sets its limits
before it imports the model, builds the problem exactly as the parent will (``ProblemRef.load``)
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


def _build(fields: dict):
    from portal_service.scenarios.reference import ProblemRef

    return ProblemRef.from_fields(fields).load()


def _near_limit(memory_bytes: int, margin: int = 32 * 1024 * 1024) -> bool:
    """Whether this process's address space has come within ``margin`` of its limit."""
    try:
        with open("/proc/self/status") as status:
            for line in status:
                if line.startswith("VmPeak:"):
                    return int(line.split()[1]) * 1024 >= memory_bytes - margin
    except OSError:
        pass
    return False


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
            problem = _build(request["problem"])
            reply = {"ok": True, "sizes": sizes_of(problem, time.perf_counter() - started).fields()}
        except ProblemError as exc:
            reply = {"ok": False, "kind": "problem", "path": exc.path, "message": exc.message}
    except MemoryError:
        reply = {"ok": False, "kind": "memory", "path": "", "message": "out of memory"}
    except Exception as exc:  # any other failure is reported as one line, never a traceback
        import traceback

        traceback.print_exc()
        if _near_limit(int(request["memory_bytes"])):  # C code out of memory raises what it likes
            reply = {"ok": False, "kind": "memory", "path": "", "message": "out of memory"}
        else:
            reply = {"ok": False, "kind": "internal", "path": "", "message": f"{type(exc).__name__}: {exc}"}
    out.write(json.dumps(reply) + "\n")
    out.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main())
