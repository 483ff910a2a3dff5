"""Simulator steps per second against unified-planning's SequentialSimulator, on the same walks.

The scenarios are office and elevator (STRIPS: four masks per action) and the built-in ward
(sensing by conditional effects under forall, a quantified effect, action costs: its sensing
actions take the general path), in one run, so ward's figures against office's say what the general path costs.

For each scenario, one world (drawn with seed 0) is the initial state of a classical problem,
written with ``pddl_problem_text`` and parsed by unified-planning's ``PDDLReader`` together with
the scenario's ``domain.pddl``: the same grounded problem for both simulators. A random walk of
applicable actions (restarting at the initial state every 200 steps or at the goal) is drawn
once with our simulator; then, side by side (ours, unified-planning, ours again; ours is the
mean of its two runs):

- ``step``: the transition alone, replayed over the walk's (state, action) pairs:
  ``Simulator.step(s, a)`` against ``SequentialSimulator.apply(s, action, params)`` (which checks
  the preconditions and applies the effects);
- ``walk``: a whole step of a random walk as a user would write it: the applicable actions,
  the walk's choice among them, the transition and the goal test. Ours caches applicable
  actions per state (as it does in the solvers); ``walk_uncached`` clears that cache every step.
  unified-planning's ``get_applicable_actions`` checks every grounded action.

Agreement is checked outside the timing: at every step of unified-planning's walk the set of
applicable actions is ours, and at every restart and at the end each fluent atom of ours has
the same value in unified-planning's state. The judged ratio is ``walk`` (target >= 50x);
``step`` is reported beside it.

    python -m bench.simulator_speed [--scenario office elevator FOLDER] [--steps 200000] [--up-steps 4000]
                              [--up-walk-steps 200]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
from bench import machine

from portal_service import scenarios
from portal_service.model.problem import load_problem
from portal_service.model.simulator import Simulator
from portal_service.planning.determinize import pddl_problem_text

RESTART = 200


def up_problem(problem, state: int, folder: Path):
    from unified_planning.io import PDDLReader
    path = folder / "problem.pddl"
    path.write_text(pddl_problem_text(problem, state))
    return PDDLReader().parse_problem(str(problem.files.domain), str(path))


def walk(sim: Simulator, start: int, steps: int, picks: np.ndarray) -> list[tuple[int, int]]:
    """The (state, action) pairs of a random walk of applicable actions from ``start``."""
    pairs, state = [], start
    for i in range(steps):
        actions = sim.applicable_actions(state)
        a = actions[int(picks[i] * len(actions))]
        pairs.append((state, a))
        state = sim.step(state, a).state
        if sim.is_goal(state) or i % RESTART == RESTART - 1:
            state = start
    return pairs


def restarts(pairs: list[tuple[int, int]], start: int) -> list[bool]:
    """Whether pair i begins at the initial state after a restart (so unified-planning's walk does too)."""
    return [i == 0 or (s == start and (i % RESTART == 0 or pairs[i - 1][0] != start)) for i, (s, _a) in
            enumerate(pairs)]


def ours_step_rate(sim: Simulator, pairs) -> float:
    t0 = time.perf_counter()
    for s, a in pairs:
        sim.step(s, a)
    return len(pairs) / (time.perf_counter() - t0)


def ours_walk_rate(sim: Simulator, start: int, picks: np.ndarray, steps: int, cached: bool) -> float:
    state = start
    t0 = time.perf_counter()
    for i in range(steps):
        if not cached:
            sim._applicable_cache.clear()
        actions = sim.applicable_actions(state)
        state = sim.step(state, actions[int(picks[i] * len(actions))]).state
        if sim.is_goal(state) or i % RESTART == RESTART - 1:
            state = start
    return steps / (time.perf_counter() - t0)


class UpSide:
    """unified-planning's simulator on the same problem, with our action indices mapped to its actions."""

    def __init__(self, problem, start: int, folder: Path):
        from unified_planning.shortcuts import SequentialSimulator, get_environment
        get_environment().credits_stream = None
        self.problem = problem
        self.up = up_problem(problem, start, folder)
        self.sim = SequentialSimulator(problem=self.up)
        self.initial = self.sim.get_initial_state()
        self.names = {a.name: a.index for a in problem.task.actions}
        # Every grounded action, by our name: "(move h0 h1)" -> (move, (h0, h1)).
        self.ground = {}
        for action, params in self._all_ground():
            self.ground[self.key(action, params)] = (action, params)
        em = self.up.environment.expression_manager
        self.atoms = []
        for i, atom in enumerate(problem.task.atoms):
            pred, *args = atom.strip("()").split()
            fluent = self.up.fluent(pred)
            self.atoms.append((i, fluent(*[self.up.object(x) for x in args]) if args else em.FluentExp(fluent)))

    def _all_ground(self):
        from unified_planning.engines.compilers.grounder import GrounderHelper
        for action, params, _grounded in GrounderHelper(self.up).get_grounded_actions():
            yield action, params

    @staticmethod
    def key(action, params) -> str:
        return "(" + " ".join([action.name, *(str(p) for p in params)]) + ")"

    def index(self, action, params) -> int:
        return self.names[self.key(action, params).lower()]

    def agrees(self, up_state, state: int) -> bool:
        return all(up_state.get_value(exp).bool_constant_value() == bool(state >> i & 1) for i, exp in self.atoms)

    def step_rate(self, pairs, starts: list[bool], ours: Simulator, check: list) -> float:
        """apply() over the walk; ``check`` gets (its state, ours) before each restart and at the end."""
        sim, actions = self.sim, [self.ground[self.problem.task.actions[a].name] for _s, a in pairs]
        state, elapsed, reached = self.initial, 0.0, None
        for i, ((s, a), (action, params)) in enumerate(zip(pairs, actions)):
            if starts[i]:
                if i:
                    check.append((state, reached))
                state = self.initial
            t0 = time.perf_counter()
            state = sim.apply(state, action, params)
            elapsed += time.perf_counter() - t0
            reached = ours.step(s, a).state
        check.append((state, reached))
        return len(pairs) / elapsed

    def walk_rate(self, pairs, starts: list[bool], ours: Simulator) -> tuple[float, int]:
        """The walk with unified-planning's applicable actions; how many steps' sets differed from ours."""
        sim, task = self.sim, self.problem.task
        differ, state, elapsed = 0, self.initial, 0.0
        for i, (s, a) in enumerate(pairs):
            if starts[i]:
                state = self.initial
            t0 = time.perf_counter()
            applicable = list(sim.get_applicable_actions(state))
            chosen = self.ground[task.actions[a].name]  # the walk's choice (its index among ours)
            state = sim.apply(state, *chosen)
            sim.is_goal(state)
            elapsed += time.perf_counter() - t0
            if sorted(self.index(act, params) for act, params in applicable) != list(ours.applicable_actions(s)):
                differ += 1
        return len(pairs) / elapsed, differ


def one_scenario(name: str, locations: int, steps: int, up_steps: int, up_walk_steps: int, folder: Path) -> dict:
    if name in scenarios.BUILTINS:
        problem = scenarios.load(name, locations, "high", 0)
    else:
        problem = load_problem(name)
    sim = Simulator(problem)
    rng = np.random.default_rng(0)
    world = problem.sample_world(rng)
    start = problem.initial_state(world)
    picks = rng.random(steps)
    pairs = walk(sim, start, steps, picks)
    starts = restarts(pairs, start)
    up = UpSide(problem, start, folder)

    ours_a = {"step": ours_step_rate(sim, pairs), "walk": ours_walk_rate(sim, start, picks, steps, True),
              "walk_uncached": ours_walk_rate(sim, start, picks, min(steps, 20_000), False)}
    check: list = []
    up_step = up.step_rate(pairs[:up_steps], starts[:up_steps], sim, check)
    up_walk, differ = up.walk_rate(pairs[:up_walk_steps], starts[:up_walk_steps], sim)
    ours_b = {"step": ours_step_rate(sim, pairs), "walk": ours_walk_rate(sim, start, picks, steps, True),
              "walk_uncached": ours_walk_rate(sim, start, picks, min(steps, 20_000), False)}
    ours = {k: (ours_a[k] + ours_b[k]) / 2 for k in ours_a}
    agree = sum(up.agrees(u, s) for u, s in check)
    general = len(sim.general_actions)
    label = problem.files.label if name in scenarios.BUILTINS else Path(name).name
    return {"scenario": label, "world": world, "fluent_atoms": problem.task.n_atoms,
            "ground_actions": len(problem.task.actions), "general_actions": general,
            "steps_per_s": {"ours_step": round(ours["step"]), "ours_walk": round(ours["walk"]),
                            "ours_walk_uncached": round(ours["walk_uncached"]),
                            "up_step": round(up_step, 1), "up_walk": round(up_walk, 1)},
            "ours_runs": {"before_up": {k: round(v) for k, v in ours_a.items()},
                          "after_up": {k: round(v) for k, v in ours_b.items()}},
            "ratio_step": round(ours["step"] / up_step, 1),
            "ratio_walk": round(ours["walk"] / up_walk, 1),
            "ratio_walk_uncached": round(ours["walk_uncached"] / up_walk, 1),
            "target": ">= 50x walk", "target_met": ours["walk"] / up_walk >= 50,
            "steps": {"ours": steps, "up_step": len(pairs[:up_steps]), "up_walk": len(pairs[:up_walk_steps])},
            "agreement": {"states_checked": len(check), "states_equal": agree,
                          "walk_steps_with_other_applicable_actions": differ}}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenario", nargs="+", default=["office", "elevator", "ward"],
                    help="built-in names or problem folders")
    ap.add_argument("--locations", type=int, default=4)
    ap.add_argument("--steps", type=int, default=200_000, help="steps of our walk")
    ap.add_argument("--up-steps", type=int, default=4000, help="steps unified-planning replays with apply()")
    ap.add_argument("--up-walk-steps", type=int, default=200, help="steps of unified-planning's whole walk")
    ap.add_argument("--json", metavar="PATH")
    args = ap.parse_args()
    started = machine.machine()
    with tempfile.TemporaryDirectory(prefix="bench-sim-") as tmp:
        rows = [one_scenario(name, args.locations, args.steps, args.up_steps, args.up_walk_steps, Path(tmp))
                for name in args.scenario]
    machine.write("simulator", {"rows": rows}, started, args.json)


if __name__ == "__main__":
    main()
