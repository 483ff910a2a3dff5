"""A request's solver settings, budget and step limit checked against the declared limits.

Called with the settings record (already parsed and checked by its own dataclass), before the
solver is built: a value over its limit is refused with a :class:`LimitError` naming it
(``particles 1000000000 is over the limit 100000``).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

from portal_service.errors import LimitError
from portal_service.limits import DEFAULT_LIMITS, Limits
from portal_service.solvers.base import Budget


def _number(value: Any) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value)


def check_bound(name: str, value: Any, maximum: float) -> None:
    """``value`` must be a finite number of magnitude at most ``maximum``."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise LimitError(name, f"{name} {value!r} is not a number")
    if isinstance(value, float) and not math.isfinite(value):
        raise LimitError(name, f"{name} {_number(value)} is not a finite number")
    if abs(value) > maximum:
        raise LimitError(name, f"{name} {_number(value)} is over the limit {_number(maximum)}"
                               + (" in magnitude" if value < 0 else ""))


def check_settings(algo: str, settings, limits: Limits = DEFAULT_LIMITS) -> None:
    """Every numeric field of ``algo``'s settings record of the type its default has, finite, and
    within its declared bound; the record's derived values with a bound (POMCP's ``horizon``)
    too."""
    bounds = limits.settings.get(algo, {})
    for spec in dataclasses.fields(settings):
        value = getattr(settings, spec.name)
        kind = type(spec.default) if spec.default is not dataclasses.MISSING else type(value)
        if kind is bool or kind is str:
            if type(value) is not kind:
                raise LimitError(spec.name, f"{spec.name} {value!r} is not a {kind.__name__}")
            continue
        if kind is int and (isinstance(value, bool) or not isinstance(value, int)):
            raise LimitError(spec.name, f"{spec.name} {value!r} is not a whole number")
        if spec.name in bounds:
            check_bound(spec.name, value, bounds[spec.name])
        elif isinstance(value, float) and not math.isfinite(value):
            raise LimitError(spec.name, f"{spec.name} {_number(value)} is not a finite number")
    fields = {spec.name for spec in dataclasses.fields(settings)}
    for name, maximum in bounds.items():
        if name not in fields:  # a property derived from the fields
            check_bound(name, getattr(settings, name), maximum)


def check_budget(budget: Budget, limits: Limits = DEFAULT_LIMITS) -> None:
    if budget.iterations is not None:
        check_bound("iterations", budget.iterations, limits.iterations)
    if budget.seconds is not None:
        check_bound("seconds", budget.seconds, limits.seconds)
    check_bound("first_action_factor", budget.first_action_factor, limits.first_action_factor)


def check_request(algo: str, settings, budget: Budget | None, max_steps: int,
                  limits: Limits = DEFAULT_LIMITS) -> None:
    """Refuse (:class:`LimitError`) a request whose settings record, budget (None: the solver
    takes none) or ``max_steps`` is over a limit."""
    check_settings(algo, settings, limits)
    if budget is not None:
        check_budget(budget, limits)
    if isinstance(max_steps, bool) or not isinstance(max_steps, int) or max_steps < 1:
        raise LimitError("max_steps", f"max_steps {max_steps!r} is not a positive whole number")
    check_bound("max_steps", max_steps, limits.max_steps)
