"""Expected cost under a noisy sensor, over every world and several draws of the robot's noise, at
iteration budgets: the noisy counterpart of ``bench.expected_steps``.

    python -m bench.noise_expected --settings office:2:medium ward:2:medium --misses 0 0.1 0.2 0.3 \
        --variants 3 --draws 4 --algos portal:100 ffreplan --rows docs/results/noise-expected.jsonl

Variant i (scenario seed i) is run in each of its worlds w with solver seed i, and with the robot's
noise drawn from ``--draws`` streams (seeds i, i + 1000, ...); its score is

    E_i = sum_w P(w) * mean_k cost_i(w, k),

the prior-weighted mean over the noise draws. An iteration budget makes every row the same on any
machine. With ``--robot-miss`` the robot's sensor misses that often whatever the model says (the
planners still plan with the model's figure), to see what a model too kind to the sensor costs.
Rows already in ``--rows`` are not run again.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from bench import machine
from bench.labels import label_parts
from portal_service.journal_lines import append, read_lines
from portal_service.planning.fast_downward import FastDownward
from portal_service.runner import run_episode
from portal_service.scenarios import Noise
from portal_service.scenarios.reference import ProblemRef
from portal_service.solvers.base import Budget
from portal_service.solvers.registry import needs_planner, parse_settings

DRAW_STRIDE = 1000  # the robot's k-th noise stream of variant i is seed i + k * DRAW_STRIDE


def key(row: dict) -> tuple:
    return row["setting"], row["miss"], row["variant"], row["algo"], row["draws"], row.get("robot_miss")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--settings", nargs="+", default=["office:2:medium", "elevator:2:medium", "ward:2:medium"])
    parser.add_argument("--misses", type=float, nargs="+", default=[0.0, 0.1, 0.2, 0.3])
    parser.add_argument("--variants", type=int, default=3)
    parser.add_argument("--draws", type=int, default=4)
    parser.add_argument("--algos", nargs="+", default=["portal:100", "ffreplan"])
    parser.add_argument("--max-steps", type=int, default=300)
    parser.add_argument("--robot-miss", type=float,
                        help="the robot's sensor misses this often whatever the model says (default: as the model)")
    parser.add_argument("--rows", required=True)
    args = parser.parse_args(argv)
    path = Path(args.rows)
    done = {key(row) for row in read_lines(path).entries}
    path.parent.mkdir(parents=True, exist_ok=True)
    info = machine.machine()
    for setting in args.settings:
        domain, n, variance = setting.split(":")
        for miss in args.misses:
            for variant in range(args.variants):
                ref = ProblemRef.builtin(domain, int(n), variance, variant, noise=Noise(miss=miss))
                problem = ref.load()
                planner = FastDownward(problem)
                world_noise = problem.noise if args.robot_miss is None else problem.ground_noise(miss=args.robot_miss)
                for text in args.algos:
                    algo, iterations, settings = label_parts(text)
                    row_key = (setting, miss, variant, text, args.draws, args.robot_miss)
                    if row_key in done:
                        continue
                    settings = parse_settings(algo, settings.split(",")) if settings else {}
                    budget = Budget(iterations=int(iterations)) if iterations else None
                    started = time.perf_counter()
                    expected, goals, episodes = 0.0, 0, 0
                    for world, p, _state in problem.iter_worlds():
                        costs = []
                        for k in range(args.draws):
                            # The solver's seed is the variant's; the robot's noise stream the k-th.
                            result = run_episode(problem, algo, budget or Budget(iterations=1), variant, world=world,
                                                 max_steps=args.max_steps, settings=settings,
                                                 planner=planner if needs_planner(algo, settings) else None,
                                                 world_noise=world_noise, noise_seed=variant + k * DRAW_STRIDE)
                            costs.append(result.cost)
                            goals += result.reached_goal
                            episodes += 1
                        expected += p * sum(costs) / len(costs)
                    row = {"setting": setting, "miss": miss, "variant": variant, "algo": text, "draws": args.draws,
                           **({} if args.robot_miss is None else {"robot_miss": args.robot_miss}),
                           "expected": expected, "goals": goals, "episodes": episodes, "scenario": ref.label,
                           "seconds": round(time.perf_counter() - started, 1), "machine": info,
                           "command": "python -m bench.noise_expected " + " ".join(argv or sys.argv[1:])}
                    append(path, row)  # a torn last line (an interrupted run) is cut first
                    robot = "" if args.robot_miss is None else f" (robot {args.robot_miss:g})"
                    print(f"{setting} miss {miss:g}{robot} v{variant} {text}: E {expected:.2f}, goal {goals}/{episodes} "
                          f"({row['seconds']} s)", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
