"""``portal replay``: read a recording back as a timeline, re-publish it, or verify it.

``--verify`` re-runs the recorded episode's solver in-process, with the seed, algorithm and
iteration budget the coordinator recorded in its ``episode_start`` event, feeding it the
recorded observations, and checks that it chooses the recorded actions; it reports the first
divergence. Only iteration budgets are reproducible (a time budget depends on the machine).

Its verdict is the exit code (:class:`Verdict`), so a script can tell a pass from a verify that
could not run: a time budget, no ``episode_start`` event, unusable recorded settings, or a gap
left by chunks the reader had to skip (the steps after the gap cannot be checked).
"""

from __future__ import annotations

import enum
import sys
import time

from portal_service.episode import Episode, Executed
from portal_service.scenarios.reference import ProblemRef
from portal_service.transport import messages as m
from portal_service.transport import task_messages as tm
from portal_service.transport.task_keys import task_message_type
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
        elif msg is None and task_message_type(rec.topic):
            try:
                task_msg = tm.decode_task(rec.data, getattr(tm, task_message_type(rec.topic)))
            except tm.TaskMessageError:
                lines.append(f"{stamp}  (undecodable message on {rec.topic})")
                continue
            if isinstance(task_msg, tm.TaskFeedback):
                lines.append(f"{stamp}  task {task_msg.task} feedback #{task_msg.seq}: {task_msg.action}")
            else:
                lines.append(f"{stamp}  task {task_msg.task} result: {task_msg.outcome} in {task_msg.steps} steps")
        elif msg is None:
            lines.append(f"{stamp}  (undecodable message on {rec.topic})")
    return lines


class Verdict(enum.IntEnum):
    """The outcome of ``--verify``; its value is the exit code (2 stays bad input)."""

    VERIFIED = 0  # every recorded action was chosen again
    DIVERGED = 1  # the re-run chose another action, or could not go on, at some step
    NOT_VERIFIED = 3  # the verify could not run, or not over the whole episode


def verify(records) -> tuple[bool, str]:
    """(every recorded action was chosen again, verdict text)."""
    verdict, text = check(records)
    return verdict is Verdict.VERIFIED, text


def check(records, recording: Recording | None = None) -> tuple[Verdict, str]:
    """The verdict of re-running ``records``; ``recording`` says whether chunks were skipped."""
    from portal_service.model.simulator import Simulator

    gap = _gap_text(recording)
    if not any(isinstance(r.message, m.Event) and r.message.kind == "episode_start" for r in records) and \
            any(isinstance(r.message, m.Event) and r.message.kind == "task_start" for r in records):
        return check_tasks(records, gap)
    start = next((r.message for r in records if isinstance(r.message, m.Event) and r.message.kind == "episode_start"),
                 None)
    if start is None:
        where = f" ({gap}: it may have been there)" if gap else ""
        return Verdict.NOT_VERIFIED, f"not verified: the recording has no episode_start event{where}"
    d = start.detail
    if recorded_budget_kind(d) == "seconds":
        return Verdict.NOT_VERIFIED, ("not verified: the episode ran on a time budget; "
                                      "only iteration budgets (or none) can be verified")
    problem = ProblemRef.from_record(d).load()
    sim = Simulator(problem)
    # Recordings made before the settings were recorded re-run with today's defaults, which
    # have changed since; a divergence there may be that, so every verdict says it.
    caveat = "" if "settings" in d or "solver_settings" in d else \
        " (the recording names no solver settings; today's defaults were used)"
    if not gap:
        verdict, text = _replay_actions(problem, sim, records, start)
        return verdict, text + caveat
    # Skipped chunks: only the steps before the first missing action or observation can be
    # checked; a later difference would be the gap's, not the solver's.
    missing = _first_missing_step(records, start)
    before = [r for r in records if not (isinstance(r.message, (m.Action, m.Observation))
                                         and r.message.episode == start.episode and r.message.seq >= missing)]
    verdict, text = _replay_actions(problem, sim, before, start)
    if verdict is not Verdict.VERIFIED:
        return verdict, text + caveat
    checked = sum(1 for r in before if isinstance(r.message, m.Action) and r.message.episode == start.episode)
    end = next((r.message for r in records if isinstance(r.message, m.Event) and r.message.kind == "episode_end"
                and r.message.episode == start.episode), None)
    if end is not None and missing > checked and end.detail.get("steps") == checked:
        # Nothing the re-run reads is missing: the lost messages were statistics, jobs, states.
        return Verdict.VERIFIED, (f"verified: all {checked} actions chosen again ({gap}, but every action and "
                                  f"observation of the {checked} steps episode_end counts was read){caveat}")
    done = f"the {checked} actions before step {missing} were chosen again" if checked else "no step before it"
    later = (f"the steps from {missing} on cannot be checked" if end is not None
             else "no episode_end was read, so later steps may be missing")
    return Verdict.NOT_VERIFIED, f"not verified to the end: {gap}; {done}; {later}{caveat}"


def check_tasks(records, gap: str = "") -> tuple[Verdict, str]:
    """A recording of ``portal serve``: every task it holds verified on its own, one line each;
    the verdict is the worst of theirs. A task resumed after a restart of serve is not
    verified: its solver was rebuilt from the journal, with a fresh random stream."""
    from portal_service.model.simulator import Simulator

    events = [r.message for r in records if isinstance(r.message, m.Event)]
    resumed = {e.episode for e in events if e.kind == "task_resumed"}
    lines, verdicts = [], []
    for start in (e for e in events if e.kind == "task_start"):
        d = start.detail
        if gap:
            verdict, text = Verdict.NOT_VERIFIED, f"not verified: {gap}"
        elif start.episode in resumed:
            verdict, text = Verdict.NOT_VERIFIED, "not verified: resumed after a restart of serve"
        elif recorded_budget_kind(d) == "seconds":
            verdict, text = Verdict.NOT_VERIFIED, "not verified: a time budget; only iteration budgets (or none) can be verified"
        elif d.get("inline") or d.get("kind") == "inline":
            verdict, text = Verdict.NOT_VERIFIED, "not verified: its problem was sent inline, which the recording lacks"
        else:
            problem = ProblemRef.from_record(d).load()
            solver_start = m.Event(episode=start.episode, kind=start.kind, stamp=start.stamp,
                                   detail={**d, "seed": int(d.get("solver_seed", 0))})
            verdict, text = _replay_actions(problem, Simulator(problem), records, solver_start)
        verdicts.append(verdict)
        lines.append(f"task {start.episode}: {text}")
    worst = Verdict.DIVERGED if Verdict.DIVERGED in verdicts else \
        Verdict.NOT_VERIFIED if Verdict.NOT_VERIFIED in verdicts else Verdict.VERIFIED
    return worst, "\n".join(lines)


def _gap_text(recording: Recording | None) -> str:
    """'' for a recording read whole, else what the reader had to skip."""
    if recording is None or not (recording.unreadable or recording.orphans):
        return ""
    return f"the recording has a gap ({lost_text(recording)})"


def lost_text(recording: Recording) -> str:
    chunks = len(recording.unreadable)
    lost = recording.lost_messages
    what = "an unknown number of messages" if lost is None else f"{lost} messages"
    where = ", ".join(f"byte {c.offset}" for c in recording.unreadable[:5])
    more = ", ..." if chunks > 5 else ""
    return f"{chunks} unreadable chunk{'s' if chunks != 1 else ''} skipped ({where}{more}): {what} lost"


def _first_missing_step(records, start: m.Event) -> int:
    """The first seq whose action is missing, or whose observation is, before a later action."""
    actions = {r.message.seq for r in records if isinstance(r.message, m.Action) and r.message.episode == start.episode}
    observed = {r.message.seq for r in records if isinstance(r.message, m.Observation)
                and r.message.episode == start.episode}
    last = max(actions | observed, default=0)
    for seq in range(1, last + 1):
        if seq not in actions or (seq not in observed and seq < max(actions, default=0)):
            return seq
    return last + 1


class _Diverged(Exception):
    """The re-run chose another action than the recording, or cannot take its observation."""


class _RecordingEnds(Exception):
    """The recording has no further step to check."""


class RecordedWorld:
    """The episode loop's executor for a recording: each step's observation is the recorded one,
    and the action the re-run chose must be the recorded action of that seq."""

    def __init__(self, problem, sim, actions: dict[int, m.Action], observations: dict[int, m.Observation]):
        self.problem = problem
        self.sim = sim
        self.actions = actions
        self.observations = observations
        self.checked = 0

    def execute(self, seq: int, action: int, solver) -> Executed:
        if seq not in self.actions:
            raise _RecordingEnds(f"verified: all {self.checked} actions chosen again")
        chosen = self.problem.task.actions[action].name
        if chosen != self.actions[seq].action:
            raise _Diverged(f"first divergence at step {seq}: recorded {self.actions[seq].action}, re-run chose {chosen}")
        if seq not in self.observations:
            raise _RecordingEnds(f"verified {seq - 1} actions (the recording ends before observation #{seq})")
        obs = self.observations[seq]
        if any(f not in self.problem.task.atom_index for f in obs.facts):
            raise _Diverged(f"step {seq}: the recorded observation names an unknown atom")
        self.checked = seq
        return Executed(self.sim.encode_observation(obs.failed, list(obs.facts)))


def _replay_actions(problem, sim, records, start: m.Event) -> tuple[Verdict, str]:
    """Re-run the recorded solver on the recorded observations, through the episode loop."""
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
        return Verdict.NOT_VERIFIED, f"not verified: the recorded solver settings are not usable: {exc}"
    planner = FastDownward(problem, str(d["planner_config"])) if needs_planner(str(d["algo"]), settings) else None
    budget = Budget(iterations=int(d["iterations"])) if recorded_budget_kind(d) == "iterations" else None
    solver = build_solver(str(d["algo"]), problem, planner, int(d["seed"]), settings, budget, simulator=sim)
    world = RecordedWorld(problem, sim, actions, observations)
    # Observations the recorded run found no world to explain (it recovered): the re-run must
    # find the same ones, and no others (a belief that recovered elsewhere is another run's).
    surprised = {int(r.message.detail.get("seq", 0)) for r in records if isinstance(r.message, m.Event)
                 and r.message.episode == start.episode and r.message.kind == "unexpected_observation"
                 and "recovery" in r.message.detail}

    def check_surprise(record) -> None:
        if bool(record.surprise) != (record.step in surprised):
            raise _Diverged(f"step {record.step}: the recorded observation {record.observation} "
                            + ("contradicts the model, and the recorded run did not find it so" if record.surprise
                               else "was explained by no world in the recorded run, but is in the re-run"))

    episode = Episode(solver, world, max_steps=max(actions, default=0) + 1, on_step=check_surprise)
    try:
        end = episode.run()
    except _RecordingEnds as ended:
        return Verdict.VERIFIED, str(ended)
    except _Diverged as diverged:
        return Verdict.DIVERGED, str(diverged)
    except RuntimeError as exc:
        return Verdict.DIVERGED, f"step {episode.seq}: the solver cannot go on ({exc})"
    if len(actions) > episode.steps:
        return Verdict.DIVERGED, (f"step {episode.steps + 1}: the re-run ended ({end.outcome}) where the recording "
                                  f"goes on")
    return Verdict.VERIFIED, f"verified: all {len(actions)} actions chosen again"


def recorded_budget_kind(detail: dict) -> str:
    """The budget an episode_start or task_start names: "iterations", "seconds" or "none" (a
    solver that takes no budget); recordings made before the kind was recorded say it by which
    figure is set."""
    if detail.get("iterations"):
        return "iterations"
    return "none" if detail.get("budget") == "none" else "seconds"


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
        verdict, text = check(records, recording)
        print(text)
        return int(verdict)
    for line in timeline(records):
        print(line)
    if recording.unreadable or recording.orphans:
        print(f"(recording damaged: {lost_text(recording)}; the timeline above is what could be read)",
              file=sys.stderr)
    if not recording.complete:
        print(f"(recording has no footer: read up to byte {recording.valid_bytes}; {recording.tail_error})",
              file=sys.stderr)
    return 0
