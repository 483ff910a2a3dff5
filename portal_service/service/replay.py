"""``portal replay``: read a recording back as a timeline, re-publish it, or verify it.

``--verify`` re-runs the recorded episode's solver in-process, with the seed, algorithm and
iteration budget the coordinator recorded in its ``episode_start`` event, feeding it the
recorded observations, and checks that it chooses the recorded actions; it reports the first
divergence. Only iteration budgets are reproducible (a time budget depends on the machine).
"""

from __future__ import annotations

import sys
import time

from portal_service.transport import messages as m
from portal_service.transport.mcap_reader import Recording


def _load(path: str):
    recording = Recording(path)
    records = list(recording.messages())
    return recording, records


def timeline(records) -> list[str]:
    lines = []
    t0 = records[0].log_time if records else 0
    for rec in records:
        msg = rec.message
        stamp = f"{(rec.log_time - t0) / 1e9:8.3f}s"
        if isinstance(msg, m.Action):
            lines.append(f"{stamp}  action #{msg.seq}: {msg.action}")
        elif isinstance(msg, m.Observation):
            what = "failed" if msg.failed else ("{" + ", ".join(msg.facts) + "}")
            goal = "  [goal reached]" if msg.reached_goal else ""
            lines.append(f"{stamp}  observation #{msg.seq}: {what}{goal}")
        elif isinstance(msg, m.Stats):
            p = msg.payload
            keys = ("iterations", "tree_nodes", "planner_calls", "cache_hits", "pondered", "seconds")
            lines.append(f"{stamp}  stats #{msg.seq}: " + " ".join(f"{k}={p[k]}" for k in keys if k in p))
        elif isinstance(msg, m.Event):
            detail = " ".join(f"{k}={v}" for k, v in msg.detail.items())
            lines.append(f"{stamp}  event {msg.kind}: {detail}")
        elif isinstance(msg, m.PlanResult):
            lines.append(f"{stamp}  plan {msg.job_id} from {msg.worker}: {msg.status}, {msg.cost} steps")
        elif isinstance(msg, m.PlanJob):
            lines.append(f"{stamp}  job {msg.job_id} -> {rec.topic.split('/')[3]}")
        elif msg is None:
            lines.append(f"{stamp}  (undecodable message on {rec.topic})")
    return lines


def verify(records) -> tuple[bool, str]:
    from portal_service import scenarios
    from portal_service.model.simulator import Simulator

    start = next((r.message for r in records if isinstance(r.message, m.Event) and r.message.kind == "episode_start"),
                 None)
    if start is None:
        return False, "the recording has no episode_start event"
    d = start.detail
    if not d.get("iterations"):
        return False, "the episode ran on a time budget; only iteration budgets can be verified"
    problem = scenarios.load(str(d["problem"]), int(d["locations"]), str(d["variance"]), int(d["seed"]))
    sim = Simulator(problem)
    # Recordings made before the settings were recorded re-run with today's defaults, which
    # have changed since; a divergence there may be that, so every verdict says it.
    caveat = "" if "settings" in d or "solver_settings" in d else \
        " (the recording names no solver settings; today's defaults were used)"
    ok, text = _replay_actions(problem, sim, records, start)
    return ok, text + caveat


def _replay_actions(problem, sim, records, start: m.Event) -> tuple[bool, str]:
    """Re-run the recorded solver on the recorded observations; (ok, verdict)."""
    from portal_service.planning.fast_downward import FastDownward
    from portal_service.solvers.base import Budget
    from portal_service.solvers.registry import build_solver, needs_planner, settings_from_recording

    d = start.detail

    actions = {r.message.seq: r.message for r in records if isinstance(r.message, m.Action)
               and r.message.episode == start.episode}
    observations = {r.message.seq: r.message for r in records if isinstance(r.message, m.Observation)
                    and r.message.episode == start.episode}
    try:
        settings = settings_from_recording(str(d["algo"]), d)
    except ValueError as exc:
        return False, f"the recorded solver settings are not usable: {exc}"
    planner = FastDownward(problem, str(d["planner_config"])) if needs_planner(str(d["algo"]), settings) else None
    solver = build_solver(str(d["algo"]), problem, planner, int(d["seed"]), settings,
                          Budget(iterations=int(d["iterations"])), simulator=sim)
    for seq in sorted(actions):
        if seq not in observations:
            return True, f"verified {seq - 1} actions (the recording ends before observation #{seq})"
        try:
            action, _info = solver.act()
        except RuntimeError as exc:
            return False, f"step {seq}: the solver cannot go on ({exc})"
        chosen = problem.task.actions[action].name
        if chosen != actions[seq].action:
            return False, f"first divergence at step {seq}: recorded {actions[seq].action}, re-run chose {chosen}"
        obs = observations[seq]
        if any(f not in problem.task.atom_index for f in obs.facts):
            return False, f"step {seq}: the recorded observation names an unknown atom"
        try:
            solver.update(action, sim.encode_observation(obs.failed, list(obs.facts)))
        except RuntimeError as exc:
            return False, f"step {seq}: the recorded observation is inconsistent with every world ({exc})"
    return True, f"verified: all {len(actions)} actions chosen again"


def publish(records, args) -> int:
    from portal_service.transport.session import close_session, open_session, options_from_args

    session = open_session(options_from_args(args))
    try:
        publishers = {}
        t_first = records[0].log_time if records else 0
        t_start = time.perf_counter()
        for rec in records:
            due = (rec.log_time - t_first) / 1e9 / args.speed
            delay = due - (time.perf_counter() - t_start)
            if delay > 0:
                time.sleep(delay)
            pub = publishers.get(rec.topic)
            if pub is None:
                pub = publishers[rec.topic] = session.declare_publisher(rec.topic)
            pub.put(rec.data)
        print(f"published {len(records)} messages", flush=True)
    finally:
        close_session(session)
    return 0


def main(args) -> int:
    recording, records = _load(args.file)
    if args.publish:
        return publish(records, args)
    if args.verify:
        ok, text = verify(records)
        print(text)
        return 0 if ok else 1
    for line in timeline(records):
        print(line)
    if not recording.complete:
        print(f"(recording has no footer: read up to byte {recording.valid_bytes}; {recording.tail_error})",
              file=sys.stderr)
    return 0
