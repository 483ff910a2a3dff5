"""Admission: a request checked against the declared limits (``portal_service/limits.py``)
before any work is done for it.

- :func:`check_request`: a solver's settings record, its budget and ``max_steps``;
- :class:`ProblemLoader`: a problem's texts, then its parse and grounding in a child process
  with a wall-time and a memory limit, then its grounded size and estimated memory; only a
  problem within them is built in the caller;
- :func:`memory_estimate` and :func:`check_sizes`: the estimate and the size check themselves.

Every refusal is a :class:`portal_service.errors.LimitError` naming the limit (or a
:class:`ProblemError` for a problem that is not valid). ``portal check`` and ``portal serve``
use the same functions and the same limits.
"""

from portal_service.admission.loading import LoadCancelled, ProblemLoader, load_within_limits
from portal_service.admission.requests import check_budget, check_request, check_settings
from portal_service.admission.sizes import (ProblemSizes, check_sizes, describe_within, memory_estimate,
                                            memory_estimate_mb, particles_of, sizes_of)

__all__ = ["LoadCancelled", "ProblemLoader", "ProblemSizes", "check_budget", "check_request", "check_settings",
           "check_sizes", "describe_within", "load_within_limits", "memory_estimate", "memory_estimate_mb",
           "particles_of", "sizes_of"]
