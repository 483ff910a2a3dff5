"""Simulator steps per second on a scenario: random walks of applicable actions.

    python bench/simulator.py [--scenario office] [--steps 200000]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from portal_service import scenarios
from portal_service.model.simulator import Simulator


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--scenario", default="office")
    ap.add_argument("--locations", type=int, default=4)
    ap.add_argument("--steps", type=int, default=200_000)
    args = ap.parse_args()
    problem = scenarios.load(args.scenario, args.locations, "high", 0)
    sim = Simulator(problem)
    rng = np.random.default_rng(0)
    starts = [problem.initial_state(problem.sample_world(rng)) for _ in range(64)]
    picks = rng.random(args.steps)
    # step() alone, on precomputed (state, action) pairs from random walks
    pairs, state = [], starts[0]
    for i in range(args.steps):
        actions = sim.applicable_actions(state)
        a = actions[int(picks[i] * len(actions))]
        pairs.append((state, a))
        state = sim.step(state, a).state
        if sim.is_goal(state) or i % 200 == 199:
            state = starts[i % len(starts)]
    t0 = time.perf_counter()
    for s, a in pairs:
        sim.step(s, a)
    step_rate = args.steps / (time.perf_counter() - t0)
    # a whole rollout step: applicable actions (cached) + choice + step
    t0 = time.perf_counter()
    state = starts[0]
    for i in range(args.steps):
        actions = sim.applicable_actions(state)
        state = sim.step(state, actions[int(picks[i] * len(actions))]).state
        if i % 200 == 199:
            state = starts[i % len(starts)]
    walk_rate = args.steps / (time.perf_counter() - t0)
    print(json.dumps({"scenario": problem.files.label, "steps": args.steps,
                      "step_per_s": round(step_rate), "rollout_step_per_s": round(walk_rate)}))


if __name__ == "__main__":
    main()
