"""A step's exchange with a robot over Zenoh: publish the action, await its observation.

The coordinator (one episode) and serve (a thread per task) both drive a robot this way: a
:class:`RobotLink` is the episode loop's executor (:class:`~portal_service.episode.Executor`) for
a real or simulated robot on the other end of a Zenoh session. While the robot executes the
action the solver plans on, if it ponders (POrTAL's ``ponder`` setting); else the wait blocks on
the inbox. An action not answered within ``action_timeout`` is published again with the same
seq: the robot answers a duplicate from memory and never executes it twice. Whatever else arrives
on the observation key is counted and dropped: bytes that are no observation, an observation of
another seq, action or episode.

An observation that names atoms the task does not have is taken, not dropped (a dropped answer
would be asked for again forever): the unknown atoms are left out, and the link reports them, so
the caller can say so; what the rest means is the belief's to weigh.
"""

from __future__ import annotations

import logging
import queue
import time
from typing import Callable

from portal_service.episode import Executed
from portal_service.solvers.base import Ponders
from portal_service.transport import keys
from portal_service.transport import messages as m

PONDER_SLICE = 0.02  # seconds of pondering, or of blocking on the inbox, between checks


class ActionExchange:
    def __init__(self, inbox: queue.SimpleQueue, robot: str, episode: str, atom_index, drops: m.DropCounter,
                 action_timeout: float, resend: Callable[[m.Action], None], check_stop: Callable[[], None],
                 log: logging.Logger, label: str = "", count_other_episodes: bool = True):
        """``inbox``: ``(key, payload)`` pairs of the robot's messages; those on keys other than
        its observation key are skipped. ``episode``: the id the observations must carry.
        ``resend``: publishes the action again. ``check_stop``: raises if the wait must end.
        ``log`` and ``label`` (a prefix): where a re-send is logged and how. With
        ``count_other_episodes`` false, an observation of another episode is dropped without
        being counted (serve: a robot's tasks share its observation key, and a late answer to
        the task this one preempted is no fault of this one's)."""
        self.inbox = inbox
        self.observation_key = keys.observation_key(robot)
        self.episode = episode
        self.atom_index = atom_index
        self.drops = drops
        self.action_timeout = action_timeout
        self.resend = resend
        self.check_stop = check_stop
        self.log = log
        self.label = label
        self.count_other_episodes = count_other_episodes

    def await_observation(self, solver, action: m.Action) -> tuple[m.Observation, int]:
        """The robot's observation of ``action`` (just published) and the iterations pondered meanwhile."""
        sent_at = time.perf_counter()
        pondered = 0
        ponders = isinstance(solver, Ponders) and solver.ponders_while_acting()
        while True:
            self.check_stop()
            try:
                key, payload = self.inbox.get_nowait()
            except queue.Empty:
                key = payload = None
                if ponders:
                    pondered += solver.ponder(PONDER_SLICE)
                else:
                    try:
                        key, payload = self.inbox.get(timeout=PONDER_SLICE)
                    except queue.Empty:
                        pass
            if key is None:
                if time.perf_counter() - sent_at > self.action_timeout:
                    self.log.warning("%sno observation of action %d within %.0f s; sending it again",
                                     self.label, action.seq, self.action_timeout)
                    self.resend(action)
                    sent_at = time.perf_counter()
                continue
            obs = self._valid(key, payload, action)
            if obs is not None:
                return obs, pondered

    def _valid(self, key: str, payload: bytes, action: m.Action) -> m.Observation | None:
        if key != self.observation_key:
            return None  # robot states are recorded elsewhere; this wait needs only observations
        obs = m.decode_or_drop(payload, m.Observation, key, self.drops)
        if obs is None:
            return None
        if obs.episode != self.episode or obs.seq != action.seq or obs.action != action.action:
            if obs.episode == self.episode or self.count_other_episodes:
                self.drops.record(key, "unexpected", f"seq {obs.seq} while waiting for {action.seq}")
            return None
        return obs


class RobotLink:
    """The episode loop's executor for a robot on a Zenoh session (see the module doc).

    ``publish(msg, new)`` sends an action (``new``: its first time; the caller may journal it
    and check its stop under a lock there); ``observed(obs)`` is told of each observation before
    the belief is (serve journals it); ``unknown(obs, atoms)`` of atoms an observation named that
    the task does not have."""

    def __init__(self, exchange: ActionExchange, simulator, episode: str,
                 publish: Callable[[m.Action, bool], None], observed: Callable[[m.Observation], None] | None = None,
                 unknown: Callable[[m.Observation, list[str]], None] | None = None, resent: int = 0):
        """``resent``: the seq of an action already published before this link existed (a
        resumed task's action in flight): it goes out again as a duplicate, not as new."""
        self.exchange = exchange
        self.sim = simulator
        self.episode = episode
        self.publish = publish
        self.observed = observed
        self.unknown = unknown
        self.resent = resent
        self.last: m.Observation | None = None

    def execute(self, seq: int, action: int, solver) -> Executed:
        name = self.sim.problem.task.actions[action].name
        msg = m.Action(seq=seq, episode=self.episode, action=name, stamp=time.time())
        self.publish(msg, seq != self.resent)
        obs, pondered = self.exchange.await_observation(solver, msg)
        if self.observed is not None:
            self.observed(obs)
        index = self.exchange.atom_index
        strange = [f for f in obs.facts if f not in index]
        if strange and self.unknown is not None:
            self.unknown(obs, strange)
        self.last = obs
        observation = self.sim.encode_observation(obs.failed, [f for f in obs.facts if f in index])
        return Executed(observation, {"pondered": pondered})
