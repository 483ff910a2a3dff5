"""Rollout: every particle of a node simulated under each plan step, plain loop against all at once.

POrTAL's Rollout, when it creates an action node, simulates every distinct particle of the
node under that action; the particles that see the plan's own observation go on to the next
plan step. For each scenario and number of locations, the root's belief is 1000 particles from
the exact world filter (as POrTAL's root; its distinct ones are simulated), a plan comes from
Fast Downward for one of them, and the particles at each plan step are fixed with the plain
loop. Then, side by side on exactly those (particles, action) steps (repeated, rotating the
order), in particles x steps per second:

- ``loop``: ``Simulator.step`` particle by particle (what Rollout did: the reference);
- ``step_all``: ``Simulator.step_all``, the same over ints in one call per step;
- ``sliced_each``: the particles bit-sliced, ``step_slices`` for all of them, unsliced again,
  at every step: what a caller holding ints gets from the vectorised path;
- ``sliced_kept``: sliced once at the root, stepped with ``step_slices`` along the plan (the
  plan's observation group goes on), unsliced at the end: the vectorised path with no ints in
  between.

And POrTAL's whole Rollout of that plan from a fresh root holding those 1000 particles
(``approx="siblings"``, so no planner call is timed): ``portal_rollout`` (``Portal._insert_action_node``
through ``step_all``) against ``portal_rollout_plain`` (the per-particle ``step`` loop it
replaced), with the two trees checked equal.

Every contender's next states and observations are checked equal to the loop's first. Target:
>= 10x over the loop at realistic particle counts (up to 8 distinct at 2 locations, up to 1000
at 10).

    python -m bench.rollout [--scenario office elevator] [--locations 2 10] [--repeat 30]
"""

from __future__ import annotations

import argparse
import time


import numpy as np
from bench import machine

from portal_service import scenarios
from portal_service.model.belief import WorldBelief
from portal_service.model.observation import ObservationModel
from portal_service.model.simulator import Simulator
from portal_service.planning.fast_downward import FastDownward
from portal_service.solvers.base import Budget, Context
from portal_service.solvers.portal import ObservationNode, Portal, PortalSettings

from portal_service.testing.reference import plain_expand


MIN_SECONDS = 0.3


def plan_steps(problem, sim: Simulator, seed: int) -> tuple[list[tuple[list[int], int]], int]:
    """(distinct particles, action) at each plan step, and the particles at the root."""
    rng = np.random.default_rng(seed)
    belief = WorldBelief(problem, ObservationModel(sim)).sample(1000, rng)
    particles = list(belief.counts)
    planner = FastDownward(problem)
    try:
        plan = planner.plan(particles[0]).plan
    finally:
        planner.close()
    steps, s = [], particles[0]
    for a in plan:
        steps.append((particles, a))
        nxt, obs = sim.step_all(particles, a)
        mine = sim.step(s, a)
        particles = list(dict.fromkeys(n for n, o in zip(nxt, obs) if o == mine.observation))
        s = mine.state
    return steps, len(belief.counts)


class PlainPortal(Portal):
    _insert_action_node = plain_expand


def tree(node) -> list:
    out = [(node.observation, node.value, tuple(node.belief.items()))]
    for a, act in node.children.items():
        out.append((a, act.value))
        for child in act.children.values():
            out.extend(tree(child))
    return out


def portal_rollouts(problem, sim, seed: int, repeat: int) -> dict:
    """Seconds of POrTAL's Rollout of one plan from a fresh 1000-particle root, new and plain."""
    planner = FastDownward(problem)  # Portal wants one; Rollout itself never calls it
    solvers = {}
    for name, cls in (("portal_rollout", Portal), ("portal_rollout_plain", PlainPortal)):
        solvers[name] = cls(PortalSettings(approx="siblings"),
                            Context(problem, sim, planner, np.random.default_rng(seed)), Budget(iterations=1))
    belief = solvers["portal_rollout"].root.belief
    s = next(iter(belief.counts))
    plan = planner.plan(s).plan
    planner.close()

    def fresh(solver):
        root = ObservationNode(None, None, 0, meaningful=True)
        root.belief.counts, root.belief.total = dict(belief.counts), belief.total
        solver.root = root
        return root

    trees = []
    for solver in solvers.values():
        root = fresh(solver)
        solver.rollout(s, root, plan, 0)
        trees.append(tree(root))
    assert trees[0] == trees[1], "POrTAL's Rollout differs from the per-particle loop"
    seconds = {k: 0.0 for k in solvers}
    names = list(solvers)
    for r in range(repeat):
        for name in names[r % 2:] + names[:r % 2]:
            root = fresh(solvers[name])
            t0 = time.perf_counter()
            solvers[name].rollout(s, root, plan, 0)
            seconds[name] += time.perf_counter() - t0
    return seconds


def run_loop(sim, steps):
    out = []
    for states, a in steps:
        nxt, obs = [], []
        for state in states:
            step = sim.step(state, a)
            nxt.append(step.state)
            obs.append(step.observation)
        out.append((nxt, obs))
    return out


def run_step_all(sim, steps):
    return [sim.step_all(states, a) for states, a in steps]


def observation_list(observations: dict[int, int], n: int) -> list[int]:
    out = [0] * n
    for seen, mask in observations.items():
        while mask:
            low = mask & -mask
            out[low.bit_length() - 1] = seen
            mask ^= low
    return out


def run_sliced_each(sim, steps):
    out = []
    for states, a in steps:
        n = len(states)
        columns, observations = sim.step_slices(sim.slices(states), (1 << n) - 1, a)
        out.append((sim.unslice(columns, n), observation_list(observations, n)))
    return out


def run_sliced_kept(sim, steps, plan_observations):
    n = len(steps[0][0])
    columns, active = sim.slices(steps[0][0]), (1 << n) - 1
    for (_states, a), seen in zip(steps, plan_observations):
        columns, observations = sim.step_slices(columns, active, a)
        active = observations[seen]
    return sim.unslice(columns, n, active)


def one(name: str, locations: int, repeat: int, seed: int) -> dict:
    problem = scenarios.load(name, locations, "high", seed)
    sim = Simulator(problem)
    steps, distinct_root = plan_steps(problem, sim, seed)
    particle_steps = sum(len(states) for states, _a in steps)
    reference = run_loop(sim, steps)
    plan_observations, s = [], steps[0][0][0]
    for _states, a in steps:
        step = sim.step(s, a)
        plan_observations.append(step.observation)
        s = step.state
    # Exactness before timing.
    assert run_step_all(sim, steps) == reference, "step_all differs from the loop"
    assert run_sliced_each(sim, steps) == reference, "step_slices differs from the loop"
    last_next, last_obs = reference[-1]
    assert set(run_sliced_kept(sim, steps, plan_observations)) == \
        {n for n, o in zip(last_next, last_obs) if o == plan_observations[-1]}, "kept slices differ from the loop"
    contenders = {"loop": lambda: run_loop(sim, steps), "step_all": lambda: run_step_all(sim, steps),
                  "sliced_each": lambda: run_sliced_each(sim, steps),
                  "sliced_kept": lambda: run_sliced_kept(sim, steps, plan_observations)}
    # Small workloads (8 particles) take a fraction of a millisecond: repeat them until each
    # contender has run for about MIN_SECONDS in all, or timer noise decides.
    t0 = time.perf_counter()
    run_loop(sim, steps)
    repeat = max(repeat, int(MIN_SECONDS / max(time.perf_counter() - t0, 1e-6)))
    seconds = {k: 0.0 for k in contenders}
    names = list(contenders)
    for r in range(repeat):
        for k in names[r % len(names):] + names[:r % len(names)]:
            t0 = time.perf_counter()
            contenders[k]()
            seconds[k] += time.perf_counter() - t0
    rate = {k: particle_steps * repeat / v for k, v in seconds.items()}
    portal = portal_rollouts(problem, sim, seed, repeat)
    return {"scenario": problem.files.label, "repeat": repeat, "root_particles": 1000, "root_distinct": distinct_root,
            "plan_steps": len(steps), "particle_steps": particle_steps,
            "distinct_per_step": [len(states) for states, _a in steps],
            "particle_steps_per_s": {k: round(v) for k, v in rate.items()},
            "ratio_over_loop": {k: round(v / rate["loop"], 2) for k, v in rate.items() if k != "loop"},
            "portal_rollout_ms": {k: round(1000 * v / repeat, 3) for k, v in portal.items()},
            "portal_rollout_ratio": round(portal["portal_rollout_plain"] / portal["portal_rollout"], 2),
            "target": ">= 10x sliced_kept over loop", "target_met": rate["sliced_kept"] / rate["loop"] >= 10}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenario", nargs="+", default=["office", "elevator"])
    ap.add_argument("--locations", nargs="+", type=int, default=[2, 10])
    ap.add_argument("--repeat", type=int, default=30)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", metavar="PATH")
    args = ap.parse_args()
    started = machine.machine()
    rows = [one(name, n, args.repeat, args.seed) for name in args.scenario for n in args.locations]
    machine.write("rollout", {"rows": rows}, started, args.json)


if __name__ == "__main__":
    main()
