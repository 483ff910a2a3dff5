"""The experiment grids as data: which episodes the paper's evaluation runs, and the smoke grid.

A *cell* is one (domain, candidate locations N, variance, algorithm, budget); episode i of a
cell uses seed i for the scenario variant, the true world and the solver's RNG (see
:mod:`portal_service.seeding`), so episode i meets the same world under every algorithm.

**paper** (Section IV):

- *Algorithm Comparison*: office and elevator x N in {2, 4, 6, 8, 10} x low/medium/high, with
  POrTAL and POMCP at two budgets per action in the ratio 1:4 (the paper's 4 s and 16 s), POMCP
  twice (the paper's c and, labelled "POMCP (tuned c)", c from the range of returns),
  FF-Replan (no budget: it plans once per surprise) and hindsight optimization at the small
  budget: 8 algorithm/budget cells per setting. The ward (not in the paper: conditional
  effects, quantified effects and action costs) is run as a third domain the same way:
  3 x 5 x 3 = 45 settings, 360 cells.
- *Time Comparison*: POrTAL at the paper's 2, 4, 8, 16 and 32 s per action (1:2:4:8:16),
  N in {4, 8}, high variance. The paper does not say which domain; all are run. 10 cells per
  domain, of which the 4 s and 16 s ones are Algorithm Comparison cells already (a cell is run
  once and shared): 6 new per domain, 378 distinct cells in all.

Every algorithm gets five times its budget for the first action (:class:`Budget`).

**Budget scale.** Budgets are the paper's seconds per action times ``budget_scale``
(:data:`DEFAULT_BUDGET_SCALE` = 1/16: 4 s -> 0.25 s, 16 s -> 1 s, 2..32 s -> 0.125..2 s). Why
1/16 (docs/PERFORMANCE.md has the figures):

- *Planner calls per action.* A planning job on the translate-once fast path is about ten times
  cheaper than through the full ``fast-downward.py`` driver (translate + search), which is how a
  straightforward implementation calls the planner (``python -m bench.planning_job``). The
  paper's budgets bought driver calls; the scaled ones buy fast-path searches, and the
  ``searches/action`` column of the results reports how many each cell made, so the scaled grid
  can be checked to be no more generous with planning than the paper was; ``--budget-scale``
  moves closer at a proportional cost.
- *Fairness between algorithms.* Every algorithm gets the same scaled wall clock, so the
  comparison at equal budget and the 1:4 and 1:2:4:8:16 ratios are those of the paper; the
  scale moves only the absolute level. POMCP, pure Python simulation, is slowed by the scale
  as much as POrTAL.
- *Run time.* An episode takes about (5 + steps) x its budget, and one that runs to the 300-step
  limit 305 x the budget; at the paper's own budgets the grid would take 16 times as long.
- *No oversubscription.* One episode is one Python process plus, in turns, one Fast Downward
  search: it uses one core. With ``--jobs`` at most the number of cores, each episode gets the
  wall clock its budget says.

**smoke**: the teaser, office N = 2 and ward N = 2 (low variance) with small *iteration* budgets (fast and
reproducible), 2 episodes per cell, and a short step limit; a miniature Time Comparison
(POrTAL at 5, 10, 20 iterations) so every output is exercised. Its purpose is to check the
tool, not the numbers.

The algorithms are the registry's that run in the grid (:func:`available_algorithms`): a solver
added to :data:`portal_service.solvers.registry.SOLVERS` is in every grid, under its display name.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

from portal_service.runner import DEFAULT_MAX_STEPS
from portal_service.solvers.registry import SOLVERS
from portal_service.solvers.base import Budget
from portal_service.solvers.portal import PAPER_SETTINGS

PAPER_LOCATIONS = (2, 4, 6, 8, 10)
PAPER_VARIANCES = ("low", "medium", "high")
PAPER_DOMAINS = ("office", "elevator", "ward")  # the ward: conditional effects and action costs
PLANNERS_DOMAINS = ("office", "elevator")
PAPER_ALGORITHM_BUDGETS = (4.0, 16.0)  # seconds per action, the paper's (ratio 1:4)
PAPER_HINDSIGHT_BUDGET = 4.0
PAPER_TIME_BUDGETS = (2.0, 4.0, 8.0, 16.0, 32.0)  # ratio 1:2:4:8:16
PAPER_TIME_LOCATIONS = (4, 8)
PAPER_TIME_VARIANCE = "high"
DEFAULT_BUDGET_SCALE = 1.0 / 16.0
PAPER_EPISODES = 10
SMOKE_EPISODES = 2
PLANNERS_PORTAL_ITERATIONS = (25, 100)  # the planners grid's budgets (see planners_grid)
PLANNERS_POMCP_ITERATIONS = (250, 1000)
# POMCP valuing new nodes by the particle's plan (not the paper's): a plan per new node, as POrTAL's budgets.
PLANNERS_POMCP_PLAN_ITERATIONS = (25, 100)
POMCP_PLAN_ROLLOUT = (("rollout", "plan"),)
# POMCP with its UCB1 constant set as Silver and Veness set theirs (not the paper's c = 0.1).
POMCP_TUNED = (("exploration", "auto"),)
PLANNERS_HINDSIGHT_SAMPLES = (4, 16)
# Hindsight's d* from a Dijkstra over each world's state space where it closes (the planner
# where it does not, as in the office): the same decisions, far fewer Fast Downward searches.
HINDSIGHT_SPEED = (("distances", "state-space"),)
SMOKE_MAX_STEPS = 100

# A cell stops after its first LIMIT_STOP_EPISODES episodes when every one of them ended at the
# step limit without the goal: each costs (5 + limit) x the budget (305 s for POMCP at 1 s), and
# the rest would most likely say "at the limit" again. The report lists the cells that stopped.
LIMIT_STOP_EPISODES = 3

# Reference values, per scenario variant (domain, N, variance, seed):
# The expectation over all worlds by N^3 optimal searches only up to N = 4; beyond, the exact
# search's own clairvoyant sum (the same quantity) fills it.
CLAIRVOYANT_MAX_WORLDS = 64
# The exact search at every N: where it cannot finish it still gives [lower, upper].
EXACT_MAX_LOCATIONS = max(PAPER_LOCATIONS)
# One limit for every N. N = 2 variants solve well within it; at N >= 4 the search runs to its
# limit, where more time only narrows the interval, and the grid's 450 references at 120 s each
# would be 15 h of one core, at 20 s 2.5 h. Killed after a grace period (episodes.EXACT_GRACE).
PAPER_EXACT_TIME_LIMIT = 20.0
SMOKE_EXACT_TIME_LIMIT = 10.0  # the smoke grid's N = 2 variants solve in well under a second

ALGORITHM_NAMES = {name: spec.display for name, spec in SOLVERS.items()}


def available_algorithms() -> tuple[tuple[str, ...], dict[str, str]]:
    """(the algorithms of the grids, in the registry's order; {skipped algorithm: why}, empty: every
    solver in the registry imports with it)."""
    return tuple(name for name, spec in SOLVERS.items() if spec.in_grid), {}


# The solvers each grid configures by hand (its budgets per solver); any other solver of the
# registry gets the grid's standard budgets, so a new solver is in every grid.
CONFIGURED = ("portal", "pomcp", "ffreplan", "hindsight")


def _others(algorithms: tuple[str, ...]) -> list[str]:
    return [a for a in algorithms if a not in CONFIGURED]


def _takes(budget: str, algo: str) -> bool:
    return budget in SOLVERS[algo].budgets


def _fmt(x: float) -> str:
    return f"{x:g}"


@dataclass(frozen=True, order=True)
class Setting:
    """A scenario family: episode i of it is the variant with seed i (with ``noise``, its sensor's
    miss and false-alarm rates and its grasps' fail rate; 0: the paper's)."""

    domain: str
    locations: int
    variance: str
    noise: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @property
    def key(self) -> str:
        noise = "".join(f"/{name}{value:g}" for name, value in zip(("miss", "fa", "fail"), self.noise) if value)
        return f"{self.domain}/N{self.locations}/{self.variance}{noise}"

    @property
    def noisy(self) -> bool:
        return any(self.noise)

    def ref(self, seed: int):
        """The variant of episode ``seed`` (its generator seed)."""
        from portal_service.scenarios import Noise
        from portal_service.scenarios.reference import ProblemRef

        return ProblemRef.builtin(self.domain, self.locations, self.variance, seed, noise=Noise(*self.noise))

    def load(self, seed: int):
        return self.ref(seed).load()


@dataclass(frozen=True)
class Cell:
    """One algorithm with one budget on one setting. ``paper_seconds`` is the paper's budget it scales."""

    domain: str
    locations: int
    variance: str
    algo: str
    budget_seconds: float | None = None
    budget_iterations: int | None = None
    paper_seconds: float | None = None
    max_steps: int = DEFAULT_MAX_STEPS
    noise: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """The setting's noise (miss, false alarm, fail); see :class:`Setting`."""
    robot_noise: tuple[float, float, float] | None = None
    """The simulated robot's own (miss, false alarm, fail) where it is not the model's: a robot
    noisier than the model it is planned with."""
    settings: tuple[tuple[str, int | float | str | bool], ...] = ()
    """Solver settings other than the defaults, as (name, value) pairs: how a cell varies the work
    of a solver that is not anytime (hindsight's ``samples``)."""
    speed_settings: tuple[tuple[str, int | float | str | bool], ...] = ()
    """Settings that change how a decision is computed, never which one (the solver's
    ``same_decisions``: hindsight's source of d*). The solver gets them and the record names
    them, but they are not in the key or the labels: episodes computed either way are the same
    results, and a run resumes from either."""

    def __post_init__(self):
        if self.budget_seconds is not None and self.budget_iterations is not None:
            raise ValueError("a cell has a time budget or an iteration budget, not both")
        spec = SOLVERS.get(self.algo)
        decisive = [k for k, _ in self.speed_settings if spec is None or k not in spec.same_decisions]
        if decisive:
            raise ValueError(f"{self.algo}: {', '.join(decisive)} can change its decisions, so it belongs in "
                             "the cell's settings, not its speed_settings")

    @property
    def solver_settings(self) -> dict:
        """What the solver is given: the settings and the speed settings."""
        return {**dict(self.settings), **dict(self.speed_settings)}

    @property
    def setting(self) -> Setting:
        return Setting(self.domain, self.locations, self.variance, self.noise)

    @property
    def budget_label(self) -> str:
        """The budget and any settings (``0.25s``, ``40it``, ``samples=4``; ``-``: none)."""
        parts = []
        if self.budget_seconds is not None:
            parts.append(f"{_fmt(self.budget_seconds)}s")
        elif self.budget_iterations is not None:
            parts.append(f"{self.budget_iterations}it")
        parts += [f"{k}={v}" for k, v in self.settings]
        if self.robot_noise is not None:
            parts.append("robot=" + "/".join(f"{v:g}" for v in self.robot_noise))
        return ",".join(parts) or "-"

    @property
    def effort(self) -> float:
        """What orders a solver's cells from least to most work: the budget, else ``samples``."""
        return float(self.budget_seconds or self.budget_iterations or dict(self.settings).get("samples", 0))

    @property
    def key(self) -> str:
        """What identifies the cell in the results (with the episode index: one episode)."""
        return f"{self.setting.key}/{self.algo}/{self.budget_label}/max{self.max_steps}"

    @property
    def settings_text(self) -> str:
        """The settings as the tables and legends show them (``approx=siblings choose=value``)."""
        return " ".join(f"{k}={v}" for k, v in self.settings)

    @property
    def name(self) -> str:
        """The algorithm as tables say it; POMCP with a tuned c is named so, never "POMCP" alone."""
        name = ALGORITHM_NAMES.get(self.algo, self.algo)
        if self.algo == "pomcp" and dict(self.settings).get("exploration", "fixed") != "fixed":
            name += " (tuned c)"
        return name

    @property
    def line(self) -> str:
        """The algorithm, budget and settings, as a plot legend says it."""
        parts = [self.name]
        if self.budget_seconds is not None:
            paper = f" (paper {_fmt(self.paper_seconds)} s)" if self.paper_seconds is not None else ""
            parts.append(f"{_fmt(self.budget_seconds)} s{paper}")
        elif self.budget_iterations is not None:
            parts.append(f"{self.budget_iterations} it")
        if self.settings:
            parts.append(self.settings_text)
        return " ".join(parts)

    def budget(self) -> Budget:
        if self.budget_seconds is not None:
            return Budget(seconds=self.budget_seconds)
        # FF-Replan has no budget (it plans when surprised); the runner still wants one.
        return Budget(iterations=self.budget_iterations or 1)


@dataclass(frozen=True)
class Grid:
    name: str
    algorithm_comparison: tuple[Cell, ...]
    time_comparison: tuple[Cell, ...]
    default_episodes: int
    budget_scale: float | None  # None: iteration budgets, nothing scaled
    exact_time_limit: float
    skipped: dict[str, str] = field(default_factory=dict)
    clairvoyant_max_worlds: int = CLAIRVOYANT_MAX_WORLDS
    exact_max_locations: int = EXACT_MAX_LOCATIONS
    references: bool = True  # compute each setting's bounds (a run sharing them with another may skip)
    limit_stop: int | None = LIMIT_STOP_EPISODES  # None: every cell runs all its episodes

    @property
    def cells(self) -> tuple[Cell, ...]:
        """Every distinct cell, Algorithm Comparison first (a shared cell is run once)."""
        return tuple(dict.fromkeys(self.algorithm_comparison + self.time_comparison))

    @property
    def settings(self) -> tuple[Setting, ...]:
        return tuple(dict.fromkeys(c.setting for c in self.cells))

    def select(self, algorithms=None, domains=None, locations=None, variances=None,
               skip: tuple[str, ...] = ()) -> "Grid":
        """The part of the grid a shorter run covers: cells whose algorithm, domain, N and
        variance are among those given (None: all), minus cells whose ``algo/budget`` label
        (e.g. ``pomcp/1s``) starts with one of ``skip``; ``references`` in ``skip`` leaves out the
        bounds. Results stay keyed by cell, so a later run of the whole grid resumes from them."""
        def keep(c: Cell) -> bool:
            return ((algorithms is None or c.algo in algorithms) and (domains is None or c.domain in domains)
                    and (locations is None or c.locations in locations)
                    and (variances is None or c.variance in variances)
                    and not any(f"{c.algo}/{c.budget_label}".startswith(p) for p in skip))
        return dataclasses.replace(self, algorithm_comparison=tuple(filter(keep, self.algorithm_comparison)),
                                   time_comparison=tuple(filter(keep, self.time_comparison)),
                                   references=self.references and "references" not in skip)


def _scaled(paper_seconds: float, scale: float) -> float:
    return round(paper_seconds * scale, 6)


def paper_grid(budget_scale: float = DEFAULT_BUDGET_SCALE, algorithms: tuple[str, ...] | None = None,
               skipped: dict[str, str] | None = None) -> Grid:
    if not budget_scale > 0:
        raise ValueError("budget_scale must be positive")
    if algorithms is None:
        algorithms, skipped = available_algorithms()
    comparison: list[Cell] = []
    for domain in PAPER_DOMAINS:
        for variance in PAPER_VARIANCES:
            for n in PAPER_LOCATIONS:
                # POMCP runs with the paper's c and, labelled "POMCP (tuned c)", with its own
                # paper's rule for c: the paper's is nearly greedy against returns of tens.
                for algo, settings in (("portal", ()), ("pomcp", ()), ("pomcp", POMCP_TUNED)):
                    if algo in algorithms:
                        for paper in PAPER_ALGORITHM_BUDGETS:
                            comparison.append(Cell(domain, n, variance, algo, _scaled(paper, budget_scale),
                                                   paper_seconds=paper, settings=settings))
                comparison.append(Cell(domain, n, variance, "ffreplan"))
                if "hindsight" in algorithms:
                    comparison.append(Cell(domain, n, variance, "hindsight",
                                           _scaled(PAPER_HINDSIGHT_BUDGET, budget_scale),
                                           paper_seconds=PAPER_HINDSIGHT_BUDGET,
                                           speed_settings=HINDSIGHT_SPEED))
                for algo in _others(algorithms):
                    comparison += [Cell(domain, n, variance, algo, _scaled(paper, budget_scale), paper_seconds=paper)
                                   if _takes("seconds", algo) else Cell(domain, n, variance, algo)
                                   for paper in (PAPER_ALGORITHM_BUDGETS if _takes("seconds", algo) else (0,))]
    timing = [Cell(domain, n, PAPER_TIME_VARIANCE, "portal", _scaled(paper, budget_scale), paper_seconds=paper)
              for domain in PAPER_DOMAINS for n in PAPER_TIME_LOCATIONS for paper in PAPER_TIME_BUDGETS]
    return Grid("paper", tuple(comparison), tuple(timing), PAPER_EPISODES, budget_scale,
                PAPER_EXACT_TIME_LIMIT, dict(skipped or {}))


def smoke_grid(algorithms: tuple[str, ...] | None = None, skipped: dict[str, str] | None = None) -> Grid:
    if algorithms is None:
        algorithms, skipped = available_algorithms()
    m = SMOKE_MAX_STEPS
    comparison: list[Cell] = []
    # The teaser has one entity with its own two candidates (0.2, 0.8): N = 2, variance "fixed".
    for domain, n, variance in (("teaser", 2, "fixed"), ("office", 2, "low"), ("ward", 2, "low")):
        for algo, budgets in (("portal", (5, 20)), ("pomcp", (5, 20))):
            if algo in algorithms:
                comparison += [Cell(domain, n, variance, algo, budget_iterations=b, max_steps=m) for b in budgets]
        comparison.append(Cell(domain, n, variance, "ffreplan", max_steps=m))
        if "hindsight" in algorithms:
            comparison.append(Cell(domain, n, variance, "hindsight", budget_iterations=5, max_steps=m))
        for algo in _others(algorithms):
            comparison += [Cell(domain, n, variance, algo, budget_iterations=b, max_steps=m)
                           for b in ((5, 20) if _takes("iterations", algo) else (None,))]
    timing = tuple(Cell("office", 2, "low", "portal", budget_iterations=b, max_steps=m) for b in (5, 10, 20))
    return Grid("smoke", tuple(comparison), timing, SMOKE_EPISODES, None, SMOKE_EXACT_TIME_LIMIT,
                dict(skipped or {}))


def planners_grid(algorithms: tuple[str, ...] | None = None, skipped: dict[str, str] | None = None) -> Grid:
    """The planners issue's table: office and elevator, N in {2, 4}, low and high variance.

    Iteration budgets in the ratio 1:4 stand for the paper's 4 s and 16 s, so the table is
    reproducible to the action on any machine and is not bent by the load of a shared machine.
    They are chosen to be about equal time per action for POrTAL and POMCP at the large budget
    (``bench/search.py`` measures both searches' iterations per second): POrTAL 25 and 100
    iterations, POMCP 250 and 1000. POMCP runs with the paper's c = 0.1 and, labelled "POMCP (tuned c)", with
    ``exploration=auto`` (c from the range of returns, as Silver and Veness set it), at the same
    budgets (its sample runs are part of the first action's). POMCP also runs with ``rollout=plan`` (a new node valued by its particle's plan,
    not the paper's random rollout) at POrTAL's budgets, 25 and 100, since each of its
    iterations may cost a plan as POrTAL's do. POrTAL runs twice: with its defaults and as
    Algorithm 1 prints it (:data:`~portal_service.solvers.portal.PAPER_SETTINGS`). Hindsight is
    not anytime (its budget is not consulted); its work per decision is its number of sampled
    determinizations, so its two cells are ``samples`` 4 and 16 (1:4).
    Cheap cells first, so a cut-short run still fills most of the table.
    """
    if algorithms is None:
        algorithms, skipped = available_algorithms()
    settings = [(d, n, v) for d in PLANNERS_DOMAINS for n in (2, 4) for v in ("low", "high")]
    comparison: list[Cell] = []
    for d, n, v in settings:
        comparison.append(Cell(d, n, v, "ffreplan"))
    paper = tuple(PAPER_SETTINGS.items())
    for d, n, v in settings:
        comparison += [Cell(d, n, v, "portal", budget_iterations=b) for b in PLANNERS_PORTAL_ITERATIONS]
        comparison += [Cell(d, n, v, "portal", budget_iterations=b, settings=paper) for b in PLANNERS_PORTAL_ITERATIONS]
    if "hindsight" in algorithms:
        for d, n, v in settings:
            comparison += [Cell(d, n, v, "hindsight", settings=(("samples", k),), speed_settings=HINDSIGHT_SPEED)
                           for k in PLANNERS_HINDSIGHT_SAMPLES]
    if "pomcp" in algorithms:
        for d, n, v in settings:
            comparison += [Cell(d, n, v, "pomcp", budget_iterations=b) for b in PLANNERS_POMCP_ITERATIONS]
            comparison += [Cell(d, n, v, "pomcp", budget_iterations=b, settings=POMCP_TUNED)
                           for b in PLANNERS_POMCP_ITERATIONS]
        for d, n, v in settings:
            comparison += [Cell(d, n, v, "pomcp", budget_iterations=b, settings=POMCP_PLAN_ROLLOUT)
                           for b in PLANNERS_POMCP_PLAN_ITERATIONS]
    return Grid("planners", tuple(comparison), (), PAPER_EPISODES, None, PAPER_EXACT_TIME_LIMIT,
                dict(skipped or {}))


GRID_NAMES = ("paper", "smoke", "planners", "noise")


# The noise grid (issue: imperfect sensing and actions): the paper's domains at medium variance,
# the sensor's miss rate swept, and at N = 4 a false alarm and a slipping grasp beside it.
NOISE_DOMAINS = ("office", "elevator", "ward")
NOISE_LOCATIONS = (2, 4, 6)
NOISE_MISSES = (0.0, 0.1, 0.2, 0.3)
NOISE_EXTRAS = ((0.1, 0.05, 0.0), (0.1, 0.0, 0.1), (0.1, 0.05, 0.1))  # at N = 4: (miss, false alarm, fail)
NOISIER_ROBOT = ((0.1, 0.0, 0.0), (0.3, 0.0, 0.0))  # at N = 4: the model's figures, the robot's
NOISE_BUDGET = 0.25  # seconds per action
NOISE_EPISODES = 10


def noise_grid(algorithms: tuple[str, ...] | None = None, skipped: dict[str, str] | None = None) -> Grid:
    """POrTAL, POMCP (tuned c), FF-Replan and hindsight at 0.25 s per action under a noisy sensor."""
    if algorithms is None:
        algorithms, skipped = available_algorithms()
    comparison: list[Cell] = []
    for domain in NOISE_DOMAINS:
        for n in NOISE_LOCATIONS:
            noises = [(miss, 0.0, 0.0) for miss in NOISE_MISSES] + (list(NOISE_EXTRAS) if n == 4 else [])
            for noise in noises:
                if "portal" in algorithms:
                    comparison.append(Cell(domain, n, "medium", "portal", NOISE_BUDGET, noise=noise))
                if "pomcp" in algorithms:
                    comparison.append(Cell(domain, n, "medium", "pomcp", NOISE_BUDGET, noise=noise,
                                           settings=POMCP_TUNED))
                comparison.append(Cell(domain, n, "medium", "ffreplan", noise=noise))
                if "hindsight" in algorithms:
                    comparison.append(Cell(domain, n, "medium", "hindsight", noise=noise,
                                           speed_settings=HINDSIGHT_SPEED))
            if n == 4:  # planned for a sensor that misses 10% of the time, on one that misses 30%
                model, robot = NOISIER_ROBOT
                comparison.append(Cell(domain, n, "medium", "portal", NOISE_BUDGET, noise=model, robot_noise=robot))
                comparison.append(Cell(domain, n, "medium", "ffreplan", noise=model, robot_noise=robot))
    # No exact references: the exact search is the deterministic model's (a noisy model's limit
    # is an interval of its own, run apart at N = 2).
    return Grid("noise", tuple(comparison), (), NOISE_EPISODES, 1.0, 0.0, dict(skipped or {}), references=False)


def make_grid(name: str, budget_scale: float | None = None) -> Grid:
    if name == "paper":
        return paper_grid(DEFAULT_BUDGET_SCALE if budget_scale is None else budget_scale)
    if name == "smoke":
        return smoke_grid()
    if name == "planners":
        return planners_grid()
    if name == "noise":
        return noise_grid()
    raise ValueError(f"unknown grid {name!r} (choose from {', '.join(GRID_NAMES)})")
