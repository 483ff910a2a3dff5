"""The simulated robot, speaking the robot interface of ``portal_service/transport/PROTOCOL.md``.

It holds the true world (the coordinator never sees it), subscribes to
``portal/<robot>/robot/action``, executes each action with the same generative model the
planners use (with its own sensor's and actions' noise, drawn from a stream of its own; a
restarted robot replays its journal through the same draws, so it comes back to the same state) (taking ``action_time`` seconds, during which the coordinator goes on planning),
and answers with exactly one ``Observation`` carrying the action's seq, then its ``RobotState``.
A duplicated action (same seq) is answered again from memory, never executed twice; an action
older than the last one is dropped; whenever it has had no action for a second it repeats its
state, so a coordinator that joins late (or ``portal serve`` with its next task) learns that it
is there and where. It is long-lived: it serves task after task in one world (each task's
actions carry the task id as their episode), the state after one task the start of the next. A
real robot replaces this process by speaking the same keys and messages.

With a journal file, every executed action is appended (and synced) before its observation is
sent; a restarted robot replays the journal to recover its true state and its answers, so the
coordinator's re-sent action is answered, not executed again, and no action is skipped.
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from pathlib import Path

from portal_service.model.observation import GroundNoise, ObservationModel
from portal_service.model.problem import Problem
from portal_service.model.simulator import FAILED, Simulator
from portal_service.seeding import noise_rng
from portal_service import journal_lines
from portal_service.transport import keys
from portal_service.transport import messages as m
from portal_service.transport.pubsub import MessagePublisher
from portal_service.transport.session import ZenohOptions, close_session, open_session

HEARTBEAT = 1.0  # seconds between the robot's states while no action comes

log = logging.getLogger(__name__)


class Robot:
    def __init__(self, problem: Problem, world: int, robot: str, zenoh_options: ZenohOptions,
                 action_time: float = 0.0, journal: str | Path | None = None, noise: GroundNoise | None = None,
                 seed: int = 0):
        """``noise``: how this robot's sensor and actions fail (default: as its problem's model
        says), drawn from the seed's noise stream, apart from the world's and any solver's."""
        self.problem = problem
        self.sim = Simulator(problem)
        self.model = ObservationModel(self.sim, noise if noise is not None else problem.noise)
        self.rng = noise_rng(seed)
        self.world = world
        self.state = problem.initial_state(world)
        self.robot = keys.validate_robot(robot)
        self.options = zenoh_options
        self.action_time = action_time
        self.drops = m.DropCounter(f"robot {robot}")
        self.inbox: queue.SimpleQueue = queue.SimpleQueue()
        self.answers: dict[tuple[str, int], m.Observation] = {}
        self.last: tuple[str, int] | None = None
        self.executed: list[str] = []
        self.sent = {"observation": 0, "state": 0}
        self._state_seq = 0
        self.reached_goal = self.sim.is_goal(self.state)
        self.journal = Path(journal) if journal else None
        self.replayed = self._replay_journal()

    def _replay_journal(self) -> int:
        """Execute again, in the simulator only, every action the journal says was executed; a
        torn or damaged line is skipped (and counted in the log) and the lines after it are read."""
        if self.journal is None:
            return 0
        lines = journal_lines.read_lines(self.journal)
        count, skipped = 0, lines.skipped + int(lines.torn)
        for entry in lines.entries:
            try:
                action = m.Action(seq=int(entry["seq"]), episode=str(entry["episode"]), action=str(entry["action"]),
                                  stamp=float(entry["stamp"]))
            except (ValueError, KeyError, TypeError, m.MessageError):
                skipped += 1
                continue
            self._execute(action, sleep=False)
            count += 1
        log.info("replayed %d executed actions from %s (%d lines skipped)", count, self.journal, skipped)
        return count

    def _log_executed(self, action: m.Action) -> None:
        if self.journal is None:
            return
        journal_lines.append(self.journal, {"episode": action.episode, "seq": action.seq, "action": action.action,
                                            "stamp": action.stamp})

    def _robot_state(self, episode: str) -> m.RobotState:
        atoms = self.problem.task.atoms_of(self.state)
        position = next((a[1:-1].split()[1] for a in atoms if a.startswith("(robot-at ")), "unknown")
        holding = tuple(a[1:-1].split()[1] for a in atoms if a.startswith("(holding "))
        x, y = self.problem.coords.get(position, (0.0, 0.0))
        self._state_seq += 1
        return m.RobotState(seq=self._state_seq, episode=episode, position=position, x=float(x), y=float(y),
                            holding=holding, stamp=time.time())

    def serve(self, stop: threading.Event, ready=None) -> None:
        session = open_session(self.options)
        try:
            sub = session.declare_subscriber(keys.action_key(self.robot),
                                             lambda s: self.inbox.put((str(s.key_expr), bytes(s.payload))))
            obs_pub = MessagePublisher(session, keys.observation_key(self.robot), m.Observation)
            state_pub = MessagePublisher(session, keys.state_key(self.robot), m.RobotState, block=False)
            if ready is not None:
                ready()
            started = next_heartbeat = time.perf_counter()
            while not stop.is_set():
                try:
                    key, payload = self.inbox.get(timeout=0.1)
                except queue.Empty:
                    now = time.perf_counter()
                    # A restarted robot's first state is what tells serve it is back: sent before a
                    # subscriber's declaration has reached this new session it would reach no one,
                    # and serve would hear of it a heartbeat later. So it waits for one (a heartbeat
                    # at most: under access control the match is never seen).
                    first = not self.sent["state"]
                    if now >= next_heartbeat and (not first or state_pub.has_subscribers
                                                  or now - started >= HEARTBEAT):
                        state_pub.publish(self._robot_state(self.last[0] if self.last else "idle"))
                        self.sent["state"] += 1
                        next_heartbeat = now + HEARTBEAT
                    continue
                action = m.decode_or_drop(payload, m.Action, key, self.drops)
                if action is None:
                    continue
                ident = (action.episode, action.seq)
                if ident in self.answers:  # a duplicate: answer again, do not execute again
                    obs_pub.publish(self.answers[ident])
                    self.sent["observation"] += 1
                    continue
                if self.last is not None and ident[0] == self.last[0] and ident[1] < self.last[1]:
                    self.drops.record(key, "out_of_order", f"seq {action.seq} after {self.last[1]}")
                    continue
                obs = self.execute(action)
                obs_pub.publish(obs)
                self.sent["observation"] += 1
                state_pub.publish(self._robot_state(action.episode))
                self.sent["state"] += 1
                next_heartbeat = time.perf_counter() + HEARTBEAT
            sub.undeclare()
        finally:
            close_session(session)

    def execute(self, action: m.Action) -> m.Observation:
        obs = self._execute(action, sleep=True)
        self._log_executed(action)
        return obs

    def _execute(self, action: m.Action, sleep: bool) -> m.Observation:
        index = self.problem.task.action_index.get(action.action)
        if sleep and self.action_time > 0:
            time.sleep(self.action_time)
        if index is None:
            failed, facts = True, ()
        else:
            step = self.model.step(self.state, index, self.rng)
            self.state = step.state
            failed = step.observation == FAILED
            facts = tuple(self.sim.observation_facts(step.observation))
        self.executed.append(action.action)
        self.reached_goal = self.sim.is_goal(self.state)
        obs = m.Observation(seq=action.seq, episode=action.episode, action=action.action, failed=failed,
                            facts=facts, reached_goal=self.reached_goal, stamp=time.time())
        self.answers[(action.episode, action.seq)] = obs
        self.last = (action.episode, action.seq)
        return obs
