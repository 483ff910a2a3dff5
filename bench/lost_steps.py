"""Where a planner loses steps against the exact optimum: its regret at every decision it makes.

A planner is run in every world of a scenario variant (solver seed = variant seed, as in
``bench/expected_steps.py``). Its runs form a tree of histories: the worlds that share a history
hold the belief b (their (world, state) pairs), and a planner that is a function of the history
takes one action a there. Its exact regret at b is

    r(b) = Q*(b, a) - J*(b)        (``limit.values``, in cost, weighted by P(b) = sum_{w in b} P(w)),

the expected cost it adds by taking a and then acting optimally. Summed over the tree these
telescope to the planner's expected cost minus the exact optimum, which the script checks and
prints (the identity validates the analysis: a mismatch means the planner's action was not a
function of the history, or a run stopped at --max-steps). The regret is then broken down by step
index, by the number of worlds still consistent, by the kind of choice (the planner's course
from b up to the first action that splits the worlds by observation or finishes one, beside an
optimal course from b), and the costliest decisions are listed with their beliefs.

    python -m bench.lost_steps --setting elevator:4:high --variants 0 1 2 --algos portal:100 \
        [portal:400 'portal:100:choose=value' ...] [--top 8] [--max-steps 300] [--jsonl PATH]
        [--save-runs PATH | --from-runs PATH]
    python -m bench.lost_steps --table ROWS.jsonl       # the markdown tables of docs/limit.md

Several algorithms on one variant share the exact search (its memo grows with every belief valued).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections import defaultdict
from dataclasses import dataclass, field
from fractions import Fraction

from bench import machine
from bench.expected_steps import Contender, measured_args, parse_contender
from portal_service import scenarios
from portal_service.defaults import MAX_STEPS
from portal_service.limit.values import ExactValues, ValueLimitReached
from portal_service.planning.fast_downward import FastDownward
from portal_service.runner import run_episode
from portal_service.solvers.base import Budget
from portal_service.solvers.registry import needs_planner

DEPTH_BUCKETS = (0, 5, 10, 20, 30, 40, 60, 100)
WORLD_BUCKETS = (1, 2, 5, 9, 17, 33, 64)


@dataclass
class Decision:
    """A history the planner met: the worlds that share it (with their states) and its action."""

    depth: int
    belief: tuple
    actions: set = field(default_factory=set)
    children: dict = field(default_factory=dict)  # (action, observation) -> Decision
    regret: int = 0  # weighted, in the exact search's weight units


def run_worlds(problem, contender: Contender, seed: int, planner, max_steps: int):
    """Each world's episode, as (world, P(w), EpisodeResult)."""
    budget = Budget(iterations=contender.iterations or 1)
    shared = planner if needs_planner(contender.algo, contender.settings) else None
    return [(world, p, run_episode(problem, contender.algo, budget, seed, world=world, max_steps=max_steps,
                                   settings=contender.settings, planner=shared))
            for world, p, _state in problem.iter_worlds()]


def history_tree(problem, sim, runs) -> tuple[Decision, list[Decision]]:
    """The tree of the planner's histories, replayed in the simulator, and its decisions in
    order of first visit."""
    index = problem.task.action_index
    members: dict[tuple, list] = defaultdict(list)
    chosen: dict[tuple, set] = defaultdict(set)
    order: list[tuple] = []
    for world, _p, result in runs:
        state = problem.initial_state(world)
        history: tuple = ()
        for name in result.actions:
            if history not in members:
                order.append(history)
            members[history].append((world, state))
            action = index[name]
            chosen[history].add(action)
            step = sim.step(state, action)
            history = history + ((action, step.observation),)
            state = step.state
            if sim.is_goal(state):
                break
    nodes = {h: Decision(len(h), tuple(sorted(members[h])), chosen[h]) for h in order}
    for h, node in nodes.items():
        if h:
            nodes[h[:-1]].children[h[-1]] = node
    return nodes[()], [nodes[h] for h in order]


def course(node: Decision, limit: int = 200) -> list[int]:
    """The planner's actions from ``node`` until one splits its worlds or finishes one."""
    out = []
    while node is not None and len(out) < limit and len(node.actions) == 1:
        (action,) = node.actions
        out.append(action)
        nxt = [c for (a, _o), c in node.children.items() if a == action]
        if len(nxt) != 1 or [w for w, _s in nxt[0].belief] != [w for w, _s in node.belief]:
            break
        node = nxt[0]
    return out


def verb(name: str) -> str:
    return name.strip("()").split()[0]


def last_arg(name: str) -> str:
    return name.strip("()").split()[-1]


def part_of(cell: str) -> tuple[str, str]:
    """(what kind of part, which) of the building a cell is in: elevator's floor (f1x2y1: floor
    f1), office's room (ra01 and its table rat0: room ra; the hall h2: h)."""
    if cell[:1] == "f" and cell[1:2].isdigit():
        return "floor", cell[:2]
    if cell[:1] == "r" and cell[1:2].isalpha() and len(cell) > 2:
        return "room", cell[:2]
    return "room", cell.rstrip("0123456789") or cell


def compress(names: list[str]) -> str:
    """Moves folded into one arrow per run of moves: 'move x5 -> f2t1, (sense f2t1)'."""
    out, moves, dest = [], 0, None
    for n in names:
        if verb(n) == "move":
            moves, dest = moves + 1, last_arg(n)
            continue
        if moves:
            out.append(f"move x{moves} -> {dest}")
            moves = 0
        out.append(n)
    if moves:
        out.append(f"move x{moves} -> {dest}")
    return ", ".join(out)


def kind_of(mine: list[str], best: list[str], here: str = "") -> str:
    """A name for the planner's choice beside an optimal one, from their courses up to the split;
    ``here`` names what the robot's cell is a candidate of (uncertain entities only)."""
    if not mine or not best:
        return "other"
    if verb(mine[0]) == "sense" and verb(best[0]) != "sense":
        return "senses here, the optimum moves on"
    if verb(best[0]) == "sense" and verb(mine[0]) != "sense":
        return f"moves on, the optimum senses here ({here or 'no candidate here'})"
    if mine[-1] == best[-1]:
        return f"same next {verb(best[-1])}, longer way" if len(mine) > len(best) else f"same next {verb(best[-1])}"
    if verb(mine[-1]) == verb(best[-1]) == "sense":
        (kind, here), there = part_of(last_arg(mine[-1])), part_of(last_arg(best[-1]))[1]
        return f"senses another cell next, {'other' if here != there else 'same'} {kind}"
    return f"{verb(mine[-1])} next where the optimum does {verb(best[-1])}"


def candidate_here(problem, belief) -> str:
    """Which uncertain entities (more than one candidate left) may be in the robot's cell."""
    cells = [a for a in problem.task.atoms_of(belief[0][1]) if a.startswith("(robot-at")]
    if not cells:
        return ""
    cell = last_arg(cells[0])
    out = []
    for i, ent in enumerate(problem.uncertainty.entities):
        left = {problem.world_choice(w)[i] for w, _s in belief}
        if len(left) > 1 and any(cell in (last_arg(f) for f in ent.candidates[d].facts) for d in left):
            out.append(f"a candidate of {ent.name}")
    return ", ".join(out)


def offered(values: ExactValues, planner, belief, action: int) -> dict:
    """Whether ``action`` begins Fast Downward's plan of some world of b (POrTAL's actions at a
    node are its particles' plans), and whether it begins a cheapest plan of some world."""
    sim, dist, cost = values.sim, values.dist, values.sim.cost
    fd = False
    for _w, s in belief:
        result = planner.plan(s)
        if result.plan and result.plan[0] == action:
            fd = True
            break
    cheapest = any(dist(s) < float("inf") and cost(action) + dist(sim.step(s, action).state) == dist(s)
                   for _w, s in belief)
    return {"fd_plan": fd, "cheapest_plan": cheapest}


def clairvoyant_course(values: ExactValues, belief, actions) -> float:
    """The value a planner whose leaves are determinized plans gives a course from ``belief``
    up to its split: its cost, then each child's clairvoyant bound sum_w P(w) d*(s_w) (the world
    told at the split), per unit weight of b. Such leaves give information no value."""
    weight, paid = values.weight(belief), 0
    for i, action in enumerate(actions):
        paid += values.weight(belief) * values.sim.cost(action)
        children = [c for c in values.successors(belief, action).values() if c]
        if i == len(actions) - 1 or len(children) != 1:
            break
        belief = children[0]
    else:
        children = [belief]
    bound = sum(values.weighted_clairvoyant(c) for c in children)
    return (paid + bound) / weight


def describe_belief(problem, values: ExactValues, belief) -> dict:
    """The robot's cell, what it holds, and each still uncertain entity's candidates with their
    probabilities given b."""
    task = problem.task
    weight = values.weight(belief)
    atoms = task.atoms_of(belief[0][1])
    known = [a for a in atoms if a.startswith(("(robot-at", "(holding", "(handed-over", "(delivered", "(reported"))]
    entities = {}
    for i, ent in enumerate(problem.uncertainty.entities):
        mass: dict[str, int] = defaultdict(int)
        for w, _s in belief:
            d = problem.world_choice(w)[i]
            mass[" ".join(last_arg(f) for f in ent.candidates[d].facts)] += values.prior[w]
        entities[ent.name] = {c: round(m / weight, 3) for c, m in sorted(mass.items(), key=lambda x: -x[1])}
    return {"state": known, "entities": entities}


def bucket(x: int, edges) -> str:
    for lo, hi in zip(edges, edges[1:]):
        if lo <= x < hi:
            return f"{lo}-{hi - 1}" if hi - 1 > lo else str(lo)
    return f">={edges[-1]}"


def analyse(problem, values: ExactValues, runs, top: int, planner=None) -> dict:
    sim = values.sim
    names = [a.name for a in problem.task.actions]
    total = values.total
    root, decisions = history_tree(problem, sim, runs)
    optimum = values.weighted_value(values.start)
    diverged = [d for d in decisions if len(d.actions) != 1]
    planner_cost = sum(values.prior[w] * r.cost for w, _p, r in runs)
    # Unfinished runs (stopped by --max-steps) still owe their optimal cost-to-go.
    unfinished = tuple(sorted((w, s) for w, _p, r in runs if not r.reached_goal
                              for s in [replay(problem, sim, w, r.actions)]))
    regrets = 0
    by_depth, by_worlds, by_kind, by_entity, by_offer, by_blind = (defaultdict(lambda: [0, 0]) for _ in range(6))
    costly = []
    for d in decisions:
        if len(d.actions) != 1:
            continue
        (action,) = d.actions
        j = values.weighted_value(d.belief)
        q = values.weighted_q(d.belief, action)
        d.regret = q - j
        regrets += d.regret
        if d.regret == 0:
            continue
        mine = [names[a] for a in course(d)]
        best = [names[a] for a in values.optimal_course(d.belief)]
        kind = kind_of(mine, best, candidate_here(problem, d.belief))
        offer = offered(values, planner, d.belief, values.optimal_course(d.belief)[0]) if planner else {}
        offer_key = ("an optimal action begins " + ("FD's plan" if offer["fd_plan"] else "no FD plan")
                     + " of a world of b" + (", and a cheapest plan of one" if offer["cheapest_plan"]
                                               else ", and no cheapest plan of any")) if offer else "not checked"
        mine_a, best_a = course(d), values.optimal_course(d.belief)
        clair = clairvoyant_course(values, d.belief, mine_a) - clairvoyant_course(values, d.belief, best_a)
        blind = "clairvoyant leaves prefer the planner's course" if clair < 0 else \
            ("clairvoyant leaves tie" if clair == 0 else "clairvoyant leaves prefer the optimal course")
        uncertain = [e.name for i, e in enumerate(problem.uncertainty.entities)
                     if len({problem.world_choice(w)[i] for w, _s in d.belief}) > 1] or ["none"]
        for table, key in ((by_depth, bucket(d.depth, DEPTH_BUCKETS)), (by_worlds, bucket(len(d.belief), WORLD_BUCKETS)),
                           (by_kind, kind), (by_entity, "+".join(uncertain)), (by_offer, offer_key),
                           (by_blind, blind)):
            table[key][0] += d.regret
            table[key][1] += 1
        costly.append((d.regret, d, mine, best, kind, offer))
    costly.sort(key=lambda x: -x[0])
    gap = planner_cost - optimum
    owed = values.weighted_value(unfinished) if unfinished else 0

    def table(t):
        return {k: {"regret": round(v[0] / total, 4), "decisions": v[1]}
                for k, v in sorted(t.items(), key=lambda kv: -kv[1][0])}

    return {
        "exact": float(Fraction(optimum, total)),
        "planner": float(Fraction(planner_cost, total)),
        "gap": float(Fraction(gap, total)),
        "regret_sum": float(Fraction(regrets, total)),
        "identity": regrets == gap + owed,
        "decisions": len(decisions), "decisions_with_regret": len(costly), "diverged": len(diverged),
        "goals": sum(r.reached_goal for _w, _p, r in runs), "worlds": len(runs),
        "by_depth": table(by_depth), "by_worlds": table(by_worlds), "by_kind": table(by_kind),
        "by_uncertain": table(by_entity), "by_offer": table(by_offer),
        "by_clairvoyant_leaves": table(by_blind),
        "top": [{"regret": round(r / total, 4), "p_belief": round(values.weight(d.belief) / total, 4),
                 "regret_given_belief": round(r / values.weight(d.belief), 3), "step": d.depth,
                 "worlds": len(d.belief), "kind": kind, **describe_belief(problem, values, d.belief),
                 "planner": compress(mine), "optimal": compress(best), **offer}
                for r, d, mine, best, kind, offer in costly[:top]],
    }


@dataclass
class KeptRun:
    """What :func:`analyse` needs of an episode kept by --save-runs."""

    actions: list
    cost: int
    reached_goal: bool


def kept_runs(path: str, setting: str, variant: int, label: str, problem, sim):
    with open(path) as f:
        for line in f:
            row = json.loads(line)
            if (row["setting"], row["variant"], row["algo"]) == (setting, variant, label):
                out = []
                for w, p, _s in problem.iter_worlds():
                    actions = row["runs"][str(w)]
                    cost = sum(sim.cost(problem.task.action_index[a]) for a in actions)
                    out.append((w, p, KeptRun(actions, cost, sim.is_goal(replay(problem, sim, w, actions)))))
                return out
    raise SystemExit(f"{path}: no runs of {setting} variant {variant} {label}")


def replay(problem, sim, world: int, actions: list[str]) -> int:
    state = problem.initial_state(world)
    for name in actions:
        state = sim.step(state, problem.task.action_index[name]).state
    return state


def print_report(label: str, got: dict) -> None:
    print(f"\n== {label}: exact {got['exact']:.3f}, planner {got['planner']:.3f}, gap {got['gap']:+.3f} "
          f"({100 * got['gap'] / got['exact']:.1f} %); regrets summed {got['regret_sum']:+.3f}: identity "
          f"{'holds' if got['identity'] else 'FAILS'} ({got['decisions']} decisions, "
          f"{got['decisions_with_regret']} with regret, {got['diverged']} diverged, "
          f"goal in {got['goals']}/{got['worlds']})")
    for name in ("by_depth", "by_worlds", "by_uncertain", "by_kind", "by_offer", "by_clairvoyant_leaves"):
        parts = ", ".join(f"{k}: {v['regret']:.2f} ({v['decisions']})" for k, v in got[name].items())
        print(f"  {name}: {parts}")
    for i, t in enumerate(got["top"], 1):
        ents = "; ".join(f"{e}: " + ", ".join(f"{c} {p}" for c, p in cands.items())
                         for e, cands in t["entities"].items() if len(cands) > 1)
        print(f"  #{i} regret {t['regret']:.3f} (P(b) {t['p_belief']}, {t['regret_given_belief']} given b), step "
              f"{t['step']}, {t['worlds']} worlds, {t['kind']}\n      at {' '.join(t['state'])}; {ents or 'world known'}"
              f"\n      planner: {t['planner']}\n      optimal: {t['optimal']}")


def markdown(path: str) -> str:
    """The tables of docs/limit.md's section on lost steps, from the rows --jsonl kept: per
    row the gap and where its regret went (the kinds of choice, and whether any world's plan
    offered the optimal action)."""
    rows = [json.loads(line) for line in open(path)]
    out = ["| setting | variant | algo | exact | planner - exact | regrets summed | optimal action in no plan "
           "| in a plan | decisions with regret |", "|" + "---|" * 9]
    for r in rows:
        offer = r.get("by_offer", {})
        none = sum(v["regret"] for k, v in offer.items() if "no FD plan" in k)
        some = sum(v["regret"] for k, v in offer.items() if "begins FD's plan" in k)
        out.append(f"| {r['setting']} | {r['variant']} | {r['algo']} | {r['exact']:.2f} | {r['gap']:+.2f} "
                   f"({100 * r['gap'] / r['exact']:.1f} %) | {r['regret_sum']:+.2f}"
                   f"{'' if r['identity'] else ' (identity fails)'} | "
                   + (f"{none:.2f} | {some:.2f}" if offer else "- | -") + f" | {r['decisions_with_regret']} |")
    kinds: dict[str, dict] = defaultdict(lambda: defaultdict(float))
    for r in rows:
        for k, v in r["by_kind"].items():  # what the robot's cell is a candidate of: in the top rows
            kinds[k.split(" (")[0]][(r["setting"], r["algo"])] += v["regret"]
    cols = list(dict.fromkeys((r["setting"], r["algo"]) for r in rows))
    count = {c: sum(1 for r in rows if (r["setting"], r["algo"]) == c) for c in cols}
    out += ["", "| kind of choice (regret per variant, mean) | " + " | ".join(f"{s} {a}" for s, a in cols) + " |",
            "|" + "---|" * (len(cols) + 1)]
    for k, v in sorted(kinds.items(), key=lambda kv: -sum(kv[1].values())):
        out.append(f"| {k} | " + " | ".join(f"{v.get(c, 0.0) / count[c]:.2f}" for c in cols) + " |")
    return "\n".join(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    if sys.argv[1:2] == ["--table"]:
        if len(sys.argv) != 3:
            ap.error("--table takes one JSONL file (rows of --jsonl)")
        try:
            print(markdown(sys.argv[2]))
        except (OSError, ValueError, KeyError) as exc:
            print(f"{sys.argv[2]}: not rows of bench.lost_steps --jsonl ({exc})", file=sys.stderr)
            raise SystemExit(2)
        return
    ap.add_argument("--setting", required=True, help="domain:N:variance, e.g. elevator:4:high")
    ap.add_argument("--variants", type=int, nargs="+", default=[0])
    ap.add_argument("--algos", nargs="+", default=["portal:100"])
    ap.add_argument("--top", type=int, default=8, help="list this many costliest decisions")
    ap.add_argument("--max-steps", type=int, default=MAX_STEPS)
    ap.add_argument("--exact-seconds", type=float, default=3600.0, help="limit of the exact search per variant")
    ap.add_argument("--jsonl", metavar="PATH", help="append one row per variant and algorithm")
    ap.add_argument("--save-runs", metavar="PATH", help="append each world's actions (to analyse again)")
    ap.add_argument("--from-runs", metavar="PATH", help="analyse the actions a --save-runs kept instead of running")
    args = ap.parse_args()
    try:
        contenders = [parse_contender(a) for a in args.algos]
        domain, n, variance = args.setting.split(":")
        problems = {v: scenarios.load(domain, int(n), variance, v) for v in args.variants}
    except ValueError as exc:
        ap.error(str(exc))
    started = machine.machine()
    # A row's command reruns it: where its runs were read back (--from-runs) it runs them again,
    # the same actions under an iteration budget; no file of this machine is named.
    kept_files = ("--jsonl", "--save-runs", "--from-runs")
    command = " ".join(["python -m bench.lost_steps", *measured_args(sys.argv[1:], kept_files)])
    for variant, problem in problems.items():
        try:
            lost_steps_of_variant(args, variant, problem, contenders, command, started)
        except ValueLimitReached as exc:
            # The rows and runs of what was analysed before stay; the runs can be analysed again.
            again = (f"; the runs kept so far are in {args.save_runs}: --from-runs {args.save_runs} analyses them again"
                     if args.save_runs and not args.from_runs else "")
            raise_it = (f"--exact-seconds {args.exact_seconds:g} raises it" if exc.which == "time"
                        else "this script has no flag for it")
            print(f"{args.setting} variant {variant}: {exc} ({raise_it}){again}", file=sys.stderr)
            raise SystemExit(2)


def lost_steps_of_variant(args, variant: int, problem, contenders, command: str, started: dict) -> None:
    """Each contender's runs in every world of ``variant``, analysed, printed and (``--jsonl``) kept."""
    t = time.perf_counter()
    values = ExactValues(problem, time_limit=args.exact_seconds)
    exact = values.value(values.start)
    print(f"{args.setting} variant {variant}: exact {float(exact):.3f} in {time.perf_counter() - t:.1f} s",
          flush=True)
    planner = FastDownward(problem)
    try:
        for c in contenders:
            t = time.perf_counter()
            if args.from_runs:
                runs = kept_runs(args.from_runs, args.setting, variant, c.label, problem, values.sim)
            else:
                runs = run_worlds(problem, c, variant, planner, args.max_steps)
            ran = time.perf_counter() - t
            if args.save_runs and not args.from_runs:
                with open(args.save_runs, "a") as f:
                    f.write(json.dumps({"setting": args.setting, "variant": variant, "algo": c.label,
                                        "runs": {w: r.actions for w, _p, r in runs}}) + "\n")
            got = analyse(problem, values, runs, args.top, planner)
            print_report(f"{args.setting} variant {variant} {c.label}", got)
            print(f"  ({ran:.0f} s to run, {time.perf_counter() - t - ran:.0f} s to analyse)", flush=True)
            if args.jsonl:
                row = {"setting": args.setting, "variant": variant, "algo": c.label, **got,
                       "seconds_run": round(ran, 1), "command": command,
                       "load_average": [round(x, 2) for x in os.getloadavg()],
                       "nproc": started["nproc"]}
                with open(args.jsonl, "a") as f:
                    f.write(json.dumps(row) + "\n")
    finally:
        planner.close()


if __name__ == "__main__":
    main()
