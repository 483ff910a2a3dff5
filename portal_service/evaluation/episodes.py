"""What one worker process does: one episode of a cell, or the reference values of one variant.

Both are plain top-level functions of picklable arguments returning a JSON-ready dict, so a
``ProcessPoolExecutor`` can run them; each builds its own problem and planner (no plan cache
is shared between episodes: an episode's budget buys what it would buy alone).

An episode's measure is its ``cost``: the sum of the costs of the actions it executed, failed
ones included (its ``steps`` in a domain without action costs; both are recorded). Reference
values, in cost, for the variant ``seed`` of a setting (the variant episode ``seed`` plays):

- ``world_optimal`` = d*(I_w) for the true world w of that episode: the cost a robot told the
  world needs. Every policy needs at least that much in that episode, so the mean over the
  same episodes is a paired lower bound on every algorithm's mean (the plots' dashed line).
- ``clairvoyant`` = sum_w P(w) d*(I_w) over all worlds of the variant (its expectation): by
  N^3 optimal searches when the variant has at most ``clairvoyant_max_worlds`` worlds, else the
  same sum as the exact search computed it (``exact_clairvoyant``, also by exact d*).
- The exact search (:func:`portal_service.limit.exact.optimum`), when N <= ``exact_max_locations``,
  within ``exact_time_limit`` seconds (the distances of every world count against it):

  - ``exact_status`` "solved": ``exact_value`` = the expected cost of the optimal policy, and
    ``exact_policy_cost`` (and ``exact_policy_steps``) what that policy spends in the episode's
    world; ``exact_lower`` = ``exact_upper`` = ``exact_value``.
  - "stopped": a limit ended it first, ``exact_stopped_by`` says which (time, nodes, memory);
    ``exact_lower`` is the best lower bound it proved, ``exact_upper`` the expected cost, over
    every world, of the best policy it found, and ``upper_policy_cost`` (``upper_policy_steps``)
    what that policy spends in the episode's world. ``exact_value`` and ``exact_policy_*`` stay
    None: no optimum was proved.
  - "killed": it overran its time limit by more than :data:`EXACT_GRACE` seconds and was
    killed (it runs in a child process of its own process group, its Fast Downward searches
    with it); "error": it raised. Neither has bounds.

  Both solved and stopped give ``exact_clairvoyant``, ``exact_expansions`` and ``exact_seconds``.
"""

from __future__ import annotations

import math
import multiprocessing
import os
import signal
import time
import traceback

from portal_service.evaluation.grid import Cell, Setting
from portal_service.runner import run_episode
from portal_service.seeding import draw_world

# The distances of every world are computed before the search first reads its clock (at N = 10,
# 1,000 worlds, that alone can outlast the search's limit), so the hard kill, meant for a search
# that no longer answers, waits well past it.
EXACT_GRACE = 90.0
# The grid stops the search by time, which is what its plan can afford; expansions are left
# practically unbounded (a test lowers them to stop a search at a known point).
EXACT_MAX_NODES = 10_000_000


def _numeric(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def robot_noise(cell: Cell, problem):
    """The simulated robot's sensor and actions where the cell says they are not the model's
    (a robot noisier than its model), or None: the model's."""
    if cell.robot_noise is None:
        return None
    from portal_service.scenarios import SLIP_ACTIONS

    return problem.ground_noise(*cell.robot_noise, SLIP_ACTIONS.get(cell.domain, ()))


def run_cell_episode(cell: Cell, episode: int, grid: str) -> dict:
    """Run episode ``episode`` (seed = episode) of ``cell``; one JSON-ready record."""
    started = time.perf_counter()
    seed = episode
    problem = cell.setting.load(seed)
    world = draw_world(problem, seed)
    result = run_episode(problem, cell.algo, cell.budget(), seed, world=world, max_steps=cell.max_steps,
                         settings=cell.solver_settings or None, world_noise=robot_noise(cell, problem))
    totals: dict[str, float] = {}
    for rec in result.trace:
        for k, v in rec.info.items():
            if _numeric(v):
                totals[k] = totals.get(k, 0) + v
    first = {k: v for k, v in (result.trace[0].info.items() if result.trace else ()) if _numeric(v)}
    planner = result.planner
    searches = planner.get("fast", 0) + planner.get("driver", 0) if planner else None
    steps = max(result.steps, 1)
    return {
        "grid": grid,
        "cell": cell.key,
        "setting": cell.setting.key,
        "domain": cell.domain,
        "locations": cell.locations,
        "variance": cell.variance,
        "noise": list(cell.noise),
        "robot_noise": list(cell.robot_noise) if cell.robot_noise is not None else None,
        "algo": cell.algo,
        "budget_seconds": cell.budget_seconds,
        "budget_iterations": cell.budget_iterations,
        "paper_seconds": cell.paper_seconds,
        "first_action_factor": cell.budget().first_action_factor,
        "max_steps": cell.max_steps,
        "settings": dict(cell.settings),
        "speed_settings": dict(cell.speed_settings),
        "episode": episode,
        "seed": seed,
        "scenario": problem.files.label,
        "problem_id": problem.problem_id,
        "world": result.world,
        "world_facts": result.world_facts,
        "steps": result.steps,
        "cost": result.cost,
        "reached_goal": result.reached_goal,
        "seconds": result.seconds,
        "wall_seconds": round(time.perf_counter() - started, 3),
        # Every plan request (cache hits included) and the Fast Downward searches actually run.
        "planner_calls": planner.get("calls") if planner else None,
        "planner_searches": searches,
        "planner_search_seconds": round(planner.get("search_seconds", 0.0), 3) if planner else None,
        "iterations": totals.get("iterations"),
        "iterations_per_action": round(totals["iterations"] / steps, 2) if "iterations" in totals else None,
        "searches_per_action": round(searches / steps, 3) if searches is not None else None,
        "info_totals": {k: round(v, 4) for k, v in totals.items()},
        "first_action": first,
        "actions": result.actions,
        "pid": os.getpid(),
    }


def _exact_child(conn, setting: Setting, seed: int, world: int, time_limit: float, max_nodes: int) -> None:
    os.setsid()  # its own process group: killing it takes its Fast Downward searches along
    # Out of the terminal's process group it would not see a Ctrl-C, so it also ends itself.
    signal.alarm(int(math.ceil(time_limit + EXACT_GRACE)) + 1)
    try:
        from portal_service.model.simulator import Simulator
        from portal_service.limit.exact import optimum

        problem = setting.load(seed)
        result = optimum(problem, max_nodes=max_nodes, time_limit=time_limit)
        sim = Simulator(problem)
        actions = result.policy.run(sim, problem, world)
        out = {"exact_lower": result.lower, "exact_upper": result.upper, "exact_clairvoyant": result.clairvoyant,
               "exact_expansions": result.expansions, "exact_seconds": round(result.seconds, 3)}
        if result.solved:
            out.update({"exact_status": "solved", "exact_value": result.value,
                        "exact_policy_steps": len(actions), "exact_policy_cost": sim.plan_cost(actions)})
        else:
            # Not the optimum's: the best policy a stopped search found, whose expectation is the upper bound.
            out.update({"exact_status": "stopped", "exact_stopped_by": result.stopped_by,
                        "upper_policy_steps": len(actions), "upper_policy_cost": sim.plan_cost(actions)})
        conn.send(out)
    except Exception as exc:
        conn.send({"exact_status": "error", "exact_error": f"{type(exc).__name__}: {exc}"})
    finally:
        conn.close()


def _exact_with_hard_limit(setting: Setting, seed: int, world: int, time_limit: float,
                           max_nodes: int = EXACT_MAX_NODES) -> dict:
    ctx = multiprocessing.get_context("fork")
    here, there = ctx.Pipe(duplex=False)
    child = ctx.Process(target=_exact_child, args=(there, setting, seed, world, time_limit, max_nodes))
    child.start()
    there.close()
    out = {"exact_status": "killed"}
    if here.poll(time_limit + EXACT_GRACE):
        try:
            out = here.recv()
        except EOFError:
            out = {"exact_status": "error", "exact_error": "the search process died"}
    if child.is_alive() or out["exact_status"] == "killed":
        try:
            os.killpg(child.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    child.join(5)
    out["exact_time_limit"] = time_limit
    return out


def compute_references(setting: Setting, seed: int, clairvoyant_max_worlds: int, exact_max_locations: int,
                       exact_time_limit: float, exact_max_nodes: int = EXACT_MAX_NODES) -> dict:
    """Reference values of the variant ``seed`` of ``setting`` (see the module docstring)."""
    from portal_service.planning.fast_downward import FastDownward
    from portal_service.limit.bounds import OptimalDistances, clairvoyant_bound

    started = time.perf_counter()
    problem = setting.load(seed)
    world = draw_world(problem, seed)
    planner = FastDownward(problem, "optimal")  # shortest plans; one cache for both values
    dist = OptimalDistances(problem, planner)
    record = {"setting": setting.key, "domain": setting.domain, "locations": setting.locations,
              "variance": setting.variance, "seed": seed, "episode": seed, "scenario": problem.files.label,
              "problem_id": problem.problem_id, "world": world, "worlds": problem.n_worlds,
              "world_optimal": dist(problem.initial_state(world)), "clairvoyant": None,
              "exact_status": "not attempted", "exact_value": None, "exact_policy_steps": None,
              "exact_policy_cost": None, "exact_lower": None, "exact_upper": None, "exact_clairvoyant": None,
              "exact_stopped_by": None, "upper_policy_steps": None, "upper_policy_cost": None}
    if problem.n_worlds <= clairvoyant_max_worlds:
        record["clairvoyant"], _per_world = clairvoyant_bound(problem, planner)
    if setting.locations <= exact_max_locations:
        record.update(_exact_with_hard_limit(setting, seed, world, exact_time_limit, exact_max_nodes))
        if record["clairvoyant"] is None:
            record["clairvoyant"] = record["exact_clairvoyant"]
    record["seconds"] = round(time.perf_counter() - started, 3)
    return record


def run_task(kind: str, args: tuple) -> dict:
    """A pool task: ``("episode", (cell, episode, grid))`` or ``("references", (setting, seed, ...))``.

    An exception is caught here, in the worker, so its one-line description names where it
    was raised; it comes back as ``{"error": ...}``.
    """
    try:
        if kind == "episode":
            return run_cell_episode(*args)
        if kind == "references":
            return compute_references(*args)
        raise ValueError(f"unknown task kind {kind!r}")
    except Exception as exc:
        return {"error": describe_error(exc)}


def describe_error(exc: BaseException) -> str:
    """One line: the exception and where it was raised."""
    tb = traceback.extract_tb(exc.__traceback__)
    where = f" ({tb[-1].filename.rsplit('/', 1)[-1]}:{tb[-1].lineno})" if tb else ""
    return f"{type(exc).__name__}: {' '.join(str(exc).split())}{where}"
