"""The uncertainty file (``uncertainty.toml``): what is hidden, and what actions reveal.

Format (see the README for a worked example)::

    [[entity]]                       # one uncertain entity; entities are independent
    name = "cup"
    candidates = [                   # exactly one candidate holds in the initial state
      { facts = ["(at cup ktable)"], p = 0.2 },
      { facts = ["(at cup desk)"], p = 0.8 },
    ]

    [[observe]]                      # what an action reveals
    action = "sense"                 # an action schema of the domain
    reveals = ["(at ?x ?c)"]         # ?c: the action's own parameter; ?x: any object
    miss = 0.1                       # optional: P(an atom that holds is not reported), default 0
    false_alarm = 0.05               # optional: P(an atom that does not hold is reported), default 0

    [[action]]                       # optional: how an action schema fails
    name = "grab"
    fail = 0.1                       # P(no effect though applicable); the robot observes the failure

    [shaping]                        # optional, POMCP's reward shaping (the paper's)
    subgoals = ["(at cup kitchen)"]
    subgoal_reward = 1.0
    found_reward = 1.0
    sense_reward = 0.1
    sense_actions = ["sense"]
    sense_reward_repeats = false     # true: every sense earns sense_reward; false: only the
                                     # first of each ground sense action on a history

This module checks the file on its own terms (types, probabilities, atom syntax); whether the
atoms name real objects and predicates is checked against the domain in ``problem.py``.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from portal_service.errors import ProblemError
from portal_service.model.grounding import parse_atom

PROBABILITY_TOLERANCE = 1e-6


@dataclass(frozen=True)
class Candidate:
    facts: tuple[str, ...]
    p: float


@dataclass(frozen=True)
class Entity:
    name: str
    candidates: tuple[Candidate, ...]


@dataclass(frozen=True)
class ObserveRule:
    action: str
    reveals: tuple[str, ...]
    miss: float = 0.0
    """P(an atom the rule reveals, and that holds, is not reported)."""
    false_alarm: float = 0.0
    """P(an atom the rule's patterns match, and that does not hold, is reported)."""


@dataclass(frozen=True)
class ActionFailure:
    """How an action schema fails: with probability ``fail`` it has no effect though applicable."""

    action: str
    fail: float


@dataclass(frozen=True)
class Shaping:
    subgoals: tuple[str, ...] = ()
    subgoal_reward: float = 1.0
    found_reward: float = 1.0
    sense_reward: float = 0.1
    sense_actions: tuple[str, ...] = ("sense",)
    sense_reward_repeats: bool = False
    """The paper says "+0.1 for each sense action". Where sensing a cell again is possible
    (domains that clear the sensed flag on every move), a bonus for every sense makes
    sense-move loops the best return a random rollout sees, and POMCP never carries an item
    to the goal. The default pays the bonus once per ground sense action (cell) on a history,
    which keeps the encouragement to explore; ``true`` is the literal reading."""


@dataclass(frozen=True)
class Uncertainty:
    path: str
    entities: tuple[Entity, ...]
    observe: tuple[ObserveRule, ...]
    shaping: Shaping | None
    failures: tuple[ActionFailure, ...] = ()

    @property
    def noisy(self) -> bool:
        """Whether any sensor or action fails (every figure 0: the model is deterministic)."""
        return any(r.miss or r.false_alarm for r in self.observe) or any(f.fail for f in self.failures)


def _atom(path: Path, where: str, text: Any) -> str:
    if not isinstance(text, str):
        raise ProblemError(path, f"{where}: expected a PDDL atom string like \"(at cup t1)\", got {text!r}")
    try:
        pred, args = parse_atom(text)
    except ValueError as exc:
        raise ProblemError(path, f"{where}: {exc}") from None
    return "(" + " ".join((pred, *args)) + ")"


def _string_list(path: Path, where: str, value: Any) -> list[Any]:
    if not isinstance(value, list):
        raise ProblemError(path, f"{where}: expected a list, got {type(value).__name__}")
    return value


def _flag(path: Path, where: str, value: Any) -> bool:
    if not isinstance(value, bool):
        raise ProblemError(path, f"{where}: expected true or false, got {value!r}")
    return value


def _number(path: Path, where: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ProblemError(path, f"{where}: expected a finite number, got {value!r}")
    return float(value)


def _probability(path: Path, where: str, value: Any) -> float:
    """A noise figure: a probability in [0, 1) (1 would be a sensor or an action that never works)."""
    p = _number(path, where, value)
    if not 0.0 <= p < 1.0:
        raise ProblemError(path, f"{where}: {p} is not a probability in [0, 1)")
    return p


def _check_keys(path: Path, where: str, table: dict, allowed: set[str]) -> None:
    unknown = sorted(set(table) - allowed)
    if unknown:
        raise ProblemError(path, f"{where}: unknown key {unknown[0]!r} (allowed: {', '.join(sorted(allowed))})")


def _tables(path: Path, data: dict, key: str, allowed: set[str]):
    """(where, table) for each [[key]] array-of-tables entry, its keys checked."""
    for i, table in enumerate(_string_list(path, key, data.get(key, []))):
        where = f"{key} #{i + 1}"
        if not isinstance(table, dict):
            raise ProblemError(path, f"{where}: expected a table")
        _check_keys(path, where, table, allowed)
        yield where, table


def parse_uncertainty(path: str | Path, text: str | None = None) -> Uncertainty:
    path = Path(path)
    if text is None:
        if not path.is_file():
            raise ProblemError(path, "file not found")
        text = path.read_text(encoding="utf-8", errors="replace")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ProblemError(path, f"invalid TOML: {exc}") from None
    except RecursionError:  # tomllib recurses once per nested array or inline table
        raise ProblemError(path, "invalid TOML: arrays or tables nested too deep") from None
    _check_keys(path, "top level", data, {"entity", "observe", "action", "shaping"})

    entities: list[Entity] = []
    seen_names: set[str] = set()
    for where, ent in _tables(path, data, "entity", {"name", "candidates"}):
        name = ent.get("name")
        if not isinstance(name, str) or not name:
            raise ProblemError(path, f"{where}: 'name' must be a non-empty string")
        where = f"entity {name!r}"
        if name in seen_names:
            raise ProblemError(path, f"{where}: defined twice")
        seen_names.add(name)
        cands_raw = _string_list(path, f"{where}.candidates", ent.get("candidates"))
        if not cands_raw:
            raise ProblemError(path, f"{where}: has no candidates")
        candidates = []
        for j, cand in enumerate(cands_raw):
            cwhere = f"{where} candidate #{j + 1}"
            if not isinstance(cand, dict):
                raise ProblemError(path, f"{cwhere}: expected a table {{ facts = [...], p = ... }}")
            _check_keys(path, cwhere, cand, {"facts", "p"})
            facts = [_atom(path, cwhere, f) for f in _string_list(path, f"{cwhere}.facts", cand.get("facts"))]
            if not facts:
                raise ProblemError(path, f"{cwhere}: 'facts' is empty")
            if "p" not in cand:
                raise ProblemError(path, f"{cwhere}: missing probability 'p'")
            p = _number(path, f"{cwhere}.p", cand["p"])
            if not 0.0 < p <= 1.0:
                raise ProblemError(path, f"{cwhere}: probability {p} is not in (0, 1]")
            candidates.append(Candidate(tuple(facts), p))
        total = sum(c.p for c in candidates)
        if abs(total - 1.0) > PROBABILITY_TOLERANCE:
            raise ProblemError(path, f"{where}: probabilities sum to {total:.6g}, not 1")
        fact_sets = [frozenset(c.facts) for c in candidates]
        if len(set(fact_sets)) != len(fact_sets):
            raise ProblemError(path, f"{where}: two candidates have the same facts")
        entities.append(Entity(name, tuple(candidates)))
    if not entities:
        raise ProblemError(path, "no [[entity]]: nothing is uncertain")

    observe: list[ObserveRule] = []
    for where, rule in _tables(path, data, "observe", {"action", "reveals", "miss", "false_alarm"}):
        action = rule.get("action")
        if not isinstance(action, str) or not action:
            raise ProblemError(path, f"{where}: 'action' must name an action schema")
        reveals = [_atom(path, f"{where} ({action})", r) for r in
                   _string_list(path, f"{where}.reveals", rule.get("reveals"))]
        if not reveals:
            raise ProblemError(path, f"{where}: 'reveals' is empty")
        observe.append(ObserveRule(action.lower(), tuple(reveals),
                                   _probability(path, f"{where} ({action}).miss", rule.get("miss", 0.0)),
                                   _probability(path, f"{where} ({action}).false_alarm",
                                                rule.get("false_alarm", 0.0))))

    failures: list[ActionFailure] = []
    seen_actions: set[str] = set()
    for where, rule in _tables(path, data, "action", {"name", "fail"}):
        name = rule.get("name")
        if not isinstance(name, str) or not name:
            raise ProblemError(path, f"{where}: 'name' must name an action schema")
        if name.lower() in seen_actions:
            raise ProblemError(path, f"{where}: action {name!r} is given twice")
        seen_actions.add(name.lower())
        if "fail" not in rule:
            raise ProblemError(path, f"{where} ({name}): missing 'fail', the probability that it has no effect")
        failures.append(ActionFailure(name.lower(), _probability(path, f"{where} ({name}).fail", rule["fail"])))

    shaping = None
    if "shaping" in data:
        raw = data["shaping"]
        if not isinstance(raw, dict):
            raise ProblemError(path, "shaping: expected a table")
        _check_keys(path, "shaping", raw, {"subgoals", "subgoal_reward", "found_reward",
                                           "sense_reward", "sense_actions", "sense_reward_repeats"})
        defaults = Shaping()
        actions = raw.get("sense_actions", list(defaults.sense_actions))
        if not all(isinstance(a, str) for a in _string_list(path, "shaping.sense_actions", actions)):
            raise ProblemError(path, "shaping.sense_actions: expected action schema names")
        shaping = Shaping(
            subgoals=tuple(_atom(path, "shaping.subgoals", g) for g in
                           _string_list(path, "shaping.subgoals", raw.get("subgoals", []))),
            subgoal_reward=_number(path, "shaping.subgoal_reward", raw.get("subgoal_reward", defaults.subgoal_reward)),
            found_reward=_number(path, "shaping.found_reward", raw.get("found_reward", defaults.found_reward)),
            sense_reward=_number(path, "shaping.sense_reward", raw.get("sense_reward", defaults.sense_reward)),
            sense_actions=tuple(a.lower() for a in actions),
            sense_reward_repeats=_flag(path, "shaping.sense_reward_repeats",
                                       raw.get("sense_reward_repeats", defaults.sense_reward_repeats)),
        )
    return Uncertainty(str(path), tuple(entities), tuple(observe), shaping, tuple(failures))
