"""The search configurations, as data (like Fast Downward's ``driver/aliases.py``).

A configuration is chosen by the features of the translated task, because a heuristic refuses
or mis-handles what it does not support (Fast Downward's documentation of each heuristic's
"supported language features"; a user never picks a heuristic). Every search uses the real
action costs (cost_type=normal, the default of each).

"satisficing" (A* with the inadmissible FF heuristic) is the default: on sampled worlds of
office and elevator its plans were as short as A*/LM-cut's, and found faster
(``bench/planning_job.py`` measures both). Plan length matters here: POrTAL inserts whole plans
into its tree and FF-Replan executes them, so a detour in a plan is a detour of the robot. FF
supports conditional effects; with axioms it over-approximates the negated ones
(approximate_negative), so a dead end it reports is one. "optimal" guarantees cheapest plans
(the bounds and hindsight optimization use it): LM-cut where it can, which supports neither
conditional effects nor axioms; hmax (admissible, supports conditional effects) with
conditional effects; blind search with axioms, for which the documentation promises no
relaxation heuristic admissible.
"""

from __future__ import annotations

from portal_service.planning.determinize import SasTemplate

SEARCHES: dict[tuple[str, str], tuple[str, ...]] = {
    ("satisficing", "strips"): ("--search", "astar(ff())"),
    ("satisficing", "conditional effects"): ("--search", "astar(ff())"),
    ("satisficing", "axioms"): ("--search", "astar(ff(axioms=approximate_negative))"),
    ("optimal", "strips"): ("--search", "astar(lmcut())"),
    ("optimal", "conditional effects"): ("--search", "astar(hmax())"),
    ("optimal", "axioms"): ("--search", "astar(blind())"),
}
CONFIGS = ("satisficing", "optimal")
DEFAULT_CONFIG = "satisficing"


def task_features(template: SasTemplate) -> str:
    """What of the translated task decides the search: "axioms", "conditional effects" or "strips"."""
    if template.has_axioms:
        return "axioms"
    return "conditional effects" if template.has_conditional_effects else "strips"
