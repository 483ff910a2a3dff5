"""What one step of an episode knows, as the pictures need it: the interface between the episode
loop (which builds a :class:`StepView` after every step) and the picture functions."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Mapping

@dataclass(frozen=True)
class StepView:
    """One step of one robot's episode, after its observation came back.

    ``belief`` maps each hidden entity to its candidates, each as (the candidate's facts as
    text, e.g. ``"(at cup t1)"``, its probability now); ``position`` is the robot's place in
    the belief's most likely state (the position predicate's argument, e.g. ``t1``), None when
    unknown; ``plan_branch`` the ground actions of the branch the root chose (may be empty);
    ``stats`` the decision's planning statistics (``iterations``, ``planner_calls``,
    ``seconds``, ...); ``events`` what happened during the step as (kind, text), the kind as
    the episode's events name it (``job_resent``, ``worker_left``, ``planning_in_process``,
    ``replan``, ``unexpected_observation``, ...)."""

    robot: str
    episode: str
    seq: int
    stamp: float
    action: str
    observation: str
    failed: bool
    belief: Mapping[str, tuple[tuple[str, float], ...]] = field(default_factory=dict)
    position: str | None = None
    plan_branch: tuple[str, ...] = ()
    stats: Mapping[str, int | float | str | bool] = field(default_factory=dict)
    events: tuple[tuple[str, str], ...] = ()

    def __post_init__(self) -> None:
        if self.seq < 0:
            raise ValueError(f"StepView.seq must be >= 0, not {self.seq}")
        if not math.isfinite(self.stamp) or self.stamp < 0:
            raise ValueError(f"StepView.stamp must be a finite time >= 0, not {self.stamp!r}")
        belief = {}
        for entity, candidates in dict(self.belief).items():
            pairs = []
            for facts, p in candidates:
                p = float(p)
                if not math.isfinite(p) or p < 0:
                    raise ValueError(f"StepView.belief[{entity!r}]: probability {p!r} of {facts!r}")
                pairs.append((str(facts), p))
            belief[str(entity)] = tuple(pairs)
        object.__setattr__(self, "belief", belief)
        object.__setattr__(self, "plan_branch", tuple(self.plan_branch))
        object.__setattr__(self, "stats", dict(self.stats))
        object.__setattr__(self, "events", tuple((str(k), str(t)) for k, t in self.events))


def belief_from_feedback(belief: Mapping[str, tuple[str, ...]]) -> dict[str, tuple[tuple[str, float], ...]]:
    """A TaskFeedback's belief (entity -> ``"<probability> <candidate facts>"`` strings) as a
    :class:`StepView` holds it (an entry that does not start with a number is skipped)."""
    out: dict[str, tuple[tuple[str, float], ...]] = {}
    for entity, entries in belief.items():
        pairs = []
        for entry in entries:
            head, _, facts = str(entry).partition(" ")
            try:
                p = float(head)
            except ValueError:
                continue
            if math.isfinite(p):
                pairs.append((facts, p))
        out[entity] = tuple(pairs)
    return out
