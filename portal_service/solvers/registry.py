"""The solvers by name, what each needs and takes, and the one function that builds one.

Every caller (``portal run``, the coordinator, ``portal replay --verify``, the evaluation grid)
builds its solver with :func:`build_solver`, from a problem, a planner, a seed, a settings record
and a budget. Settings are parsed once at the edge (:func:`parse_settings` for ``--setting
NAME=VALUE`` texts, :func:`settings_record` for a map of fields), travel and are recorded as the
record's fields (:func:`settings_fields`, JSON in ``--solver-settings`` and in the recording), and
are read back by :func:`settings_from_recording`.

To add a solver: a module in ``portal_service/solvers/`` with a frozen settings dataclass and a
class taking ``(settings, ctx, budget)``, and one :class:`SolverSpec` in :data:`SOLVERS`.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from typing import Any, Callable, Mapping, Sequence

from portal_service.model.belief import WorldBelief
from portal_service.model.observation import ObservationModel
from portal_service.model.problem import Problem
from portal_service.model.simulator import Simulator
from portal_service.seeding import belief_rng, solver_rng
from portal_service.solvers.base import Budget, Context, OnlineSolver, Planner
from portal_service.solvers.ffreplan import FFReplan, FFReplanSettings
from portal_service.solvers.hindsight import Hindsight, HindsightSettings
from portal_service.solvers.optimal import Optimal, OptimalSettings
from portal_service.solvers.pomcp import POMCP, POMCPSettings
from portal_service.solvers.portal import Portal, PortalSettings

ITERATIONS, SECONDS = "iterations", "seconds"
PLANNER = "planner"


@dataclass(frozen=True)
class SolverSpec:
    """One solver: its classes, its name in reports, what it needs and which budgets it takes."""

    name: str
    solver_class: type
    settings_class: type
    display: str
    """Its name in tables and plots (the grid's, the reports')."""
    needs: frozenset[str] = frozenset({PLANNER})
    """What the builder must be given: a ``planner`` (Fast Downward or a pool). A file a solver runs
    (the optimal solver's policy) is one of its settings, so a recording names it."""
    budgets: frozenset[str] = frozenset({ITERATIONS, SECONDS})
    """The budget options it consults; the command line refuses the others (see ``no_budget``)."""
    no_budget: str = ""
    """Why it takes no budget and what bounds its work instead (said when a budget is refused)."""
    planner_when: Callable[[Any], bool] | None = None
    """For a solver that needs a planner only with some settings: whether these do."""
    planner_config: Callable[[Any], str] | None = None
    """For a solver that needs a particular Fast Downward configuration (hindsight: shortest
    plans), the one its settings name; None: whichever the caller's (``--planner-config``)."""
    in_grid: bool = True
    """Whether the evaluation grids run it (the optimal policy is the limit's, not an online planner)."""
    same_decisions: frozenset[str] = frozenset()
    """Settings that change how a decision is computed, never which one (hindsight's source of
    d*, checked action by action in its tests): results that differ only in these are the same
    planner's (``bench/limit_doc.py`` counts them as one)."""

    def classes(self) -> tuple[type, type]:
        """(solver class, settings class)."""
        return self.solver_class, self.settings_class


SOLVERS: dict[str, SolverSpec] = {spec.name: spec for spec in (
    SolverSpec("portal", Portal, PortalSettings, "POrTAL"),
    SolverSpec("pomcp", POMCP, POMCPSettings, "POMCP", needs=frozenset(),
               planner_when=lambda settings: settings.rollout == "plan"),
    SolverSpec("ffreplan", FFReplan, FFReplanSettings, "FF-Replan",
               budgets=frozenset(), no_budget="it plans once per surprise, with the planner's own time limit"),
    SolverSpec("hindsight", Hindsight, HindsightSettings, "Hindsight",
               budgets=frozenset(), no_budget="its work per decision is its samples (--setting samples=N, default 8)",
               planner_config=lambda settings: settings.config, same_decisions=frozenset({"distances"})),
    SolverSpec("optimal", Optimal, OptimalSettings, "Optimal", needs=frozenset(), in_grid=False,
               budgets=frozenset(), no_budget="it executes the exact search's policy (--policy FILE, or computed "
                                              "when it starts within --setting time_limit=S)"),
)}
ALGORITHMS = tuple(SOLVERS)


def spec(algo: str) -> SolverSpec:
    if algo not in SOLVERS:
        raise ValueError(f"unknown algorithm {algo!r} (choose from {', '.join(ALGORITHMS)})")
    return SOLVERS[algo]


def solver_classes(algo: str) -> tuple[type, type]:
    """(solver class, settings class) of ``algo``."""
    return spec(algo).classes()


def refused_budget(algo: str, budget_option: str) -> str | None:
    """Why ``algo`` does not take this budget option (``iterations`` or ``seconds``), or None if
    it does: the one rule every command line applies to ``--iterations`` and ``--time-per-action``."""
    entry = spec(algo)
    if budget_option in entry.budgets:
        return None
    kind = "an iteration" if budget_option == ITERATIONS else "a time"
    return f"{algo} does not use {kind} budget: {entry.no_budget}"


# ---- settings: parsed once, carried and recorded as the record ----------------------------

def settings_record(algo: str, fields: Mapping[str, Any] | None = None):
    """The settings record of ``algo``: its defaults overridden by ``fields`` (typed values);
    ValueError names a field it does not have or a value its checks refuse."""
    _solver, settings_class = solver_classes(algo)
    known = {f.name for f in dataclasses.fields(settings_class)}
    unknown = [name for name in (fields or {}) if name not in known]
    if unknown:
        raise ValueError(f"{algo} has no setting {unknown[0]!r} (its settings: {', '.join(known) or 'none'})")
    try:
        return settings_class(**(fields or {}))
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{algo} settings: {exc}") from None


def as_settings(algo: str, settings=None):
    """``settings`` if it is already ``algo``'s record, else the record a map of fields (or
    None: the defaults) makes; TypeError for another solver's record."""
    if settings is None or isinstance(settings, Mapping):
        return settings_record(algo, settings)
    _solver, settings_class = solver_classes(algo)
    if not isinstance(settings, settings_class):
        raise TypeError(f"{algo} wants {settings_class.__name__}, not {type(settings).__name__}")
    return settings


def settings_fields(settings) -> dict[str, Any]:
    """Every field of a settings record: what is sent to a child process and recorded."""
    return dataclasses.asdict(settings)


def settings_json(settings) -> str:
    return json.dumps(settings_fields(settings), sort_keys=True)


def _fields_json(text: str) -> dict:
    try:
        fields = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ValueError(f"solver settings are not JSON: {exc}") from None
    if not isinstance(fields, dict):
        raise ValueError("solver settings are not a map of fields")
    return fields


def settings_from_json(algo: str, text: str):
    """The record :func:`settings_json` wrote; ValueError if it is not one of ``algo``'s."""
    return settings_record(algo, _fields_json(text))


def parse_settings(algo: str, texts: Sequence[str]) -> dict:
    """``NAME=VALUE`` texts (the command line's ``--setting``) as typed settings of ``algo``'s
    solver, checked by building them; ValueError says which one is wrong and why."""
    _solver, settings_class = solver_classes(algo)
    defaults = {f.name: f.default for f in dataclasses.fields(settings_class)}
    out: dict = {}
    for text in texts:
        name, eq, value = text.partition("=")
        name = name.strip()
        if not eq or not name:
            raise ValueError(f"setting {text!r} is not NAME=VALUE")
        if name not in defaults:
            known = ", ".join(defaults) or "none"
            raise ValueError(f"{algo} has no setting {name!r} (its settings: {known})")
        kind = type(defaults[name])
        value = value.strip()
        try:
            if kind is bool:
                if value.lower() not in ("true", "false"):
                    raise ValueError
                out[name] = value.lower() == "true"
            else:
                out[name] = kind(value)
        except ValueError:
            raise ValueError(f"setting {name}={value!r}: not {'an' if kind is int else 'a'} {kind.__name__}") from None
    try:
        settings_class(**out)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{algo} settings {', '.join(texts)}: {exc}") from None
    return out


def settings_texts(settings: dict) -> list[str]:
    """The inverse of :func:`parse_settings` (the overrides as the user gave them)."""
    return [f"{k}={str(v).lower() if isinstance(v, bool) else v}" for k, v in settings.items()]


def settings_from_recording(algo: str, detail: Mapping[str, Any]):
    """The settings record an ``episode_start`` event names: its ``solver_settings`` (every field,
    as JSON), or, in recordings made before those were recorded, its ``settings`` texts over
    today's defaults, or today's defaults. ValueError if they are not usable."""
    if "solver_settings" in detail:
        fields = _fields_json(str(detail["solver_settings"]))
        if algo == "portal":  # recorded when pipelining and pondering followed the budget's kind
            under_time = not detail.get("iterations")
            for name in ("pipeline", "ponder"):
                if fields.get(name) in ("time", "always", "never"):
                    fields[name] = fields[name] == "always" or (fields[name] == "time" and under_time)
        return settings_record(algo, fields)
    recorded = detail.get("settings", [])
    texts = list(recorded) if isinstance(recorded, (list, tuple)) else [str(recorded)]
    return settings_record(algo, parse_settings(algo, texts))


# ---- the one builder ----------------------------------------------------------------------

def needs_planner(algo: str, settings=None) -> bool:
    """Whether ``algo`` with this settings record (default: its defaults) calls a planner."""
    entry = spec(algo)
    if PLANNER in entry.needs:
        return True
    if entry.planner_when is None:
        return False
    return bool(entry.planner_when(as_settings(algo, settings)))


def planner_config(algo: str, settings, default: str) -> str:
    """The Fast Downward configuration to plan ``algo``'s jobs with: the one it needs, else ``default``.
    A planner built with another would go unused (hindsight would build its own optimal one in-process,
    beside the workers, and its searches would be counted nowhere)."""
    entry = spec(algo)
    return entry.planner_config(as_settings(algo, settings)) if entry.planner_config else default


def new_belief(problem: Problem, seed: int, simulator: Simulator | None = None,
               model: ObservationModel | None = None) -> WorldBelief:
    """The episode's belief at its start: the prior over ``problem``'s worlds, weighed by its
    observation model (default: the problem's own), particles drawn with ``seed``'s belief stream."""
    if model is None:
        model = ObservationModel(simulator or Simulator(problem), problem.noise)
    return WorldBelief(problem, model, rng=belief_rng(seed))


def build_solver(algo: str, problem: Problem, planner: Planner | None, seed: int, settings=None,
                 budget: Budget | None = None, simulator: Simulator | None = None,
                 belief: WorldBelief | None = None) -> OnlineSolver:
    """The solver ``algo`` for ``problem``, with the RNG of ``seed`` (:func:`solver_rng`), the
    ``settings`` record (default: its defaults; a map of fields is taken as overrides), the
    ``budget`` (default: one the solver does not consult, for those that take none) and the
    episode's ``belief`` (default: a new one, :func:`new_belief`), which it reads and the episode
    loop updates."""
    entry = spec(algo)
    solver_class, _settings_class = entry.classes()
    settings = as_settings(algo, settings)
    if planner is None and needs_planner(algo, settings):
        raise ValueError(f"{algo} needs a planner")
    if budget is None:
        if entry.budgets:
            raise ValueError(f"{algo} needs a budget ({' or '.join(sorted(entry.budgets))})")
        budget = Budget(iterations=1)  # not consulted
    simulator = simulator or (belief.sim if belief is not None else Simulator(problem))
    if belief is None:
        belief = new_belief(problem, seed, simulator)
    ctx = Context(problem, simulator, planner, solver_rng(seed), belief)
    return solver_class(settings, ctx, budget)
