"""A step's exchange with the robot once its action is out: await the robot's observation of it.

The coordinator (one episode) and serve (a thread per task) both drive a robot this way. While
the robot executes the action the solver plans on, if it ponders (POrTAL's ``ponder`` setting);
else the wait blocks on the inbox. An action not answered within ``action_timeout`` is
published again with the same seq: the robot answers a duplicate from memory and never executes
it twice. Whatever else arrives on the observation key is counted and dropped: bytes that are no
observation, an observation of another seq, action or episode, facts the task does not have.

The first publish of an action stays with the caller, as do the lock and journal around it; the
caller gives the re-send and the stop check, which raises the caller's own exception.
"""

from __future__ import annotations

import logging
import queue
import time
from typing import Callable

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
        if any(f not in self.atom_index for f in obs.facts):
            self.drops.record(key, "invalid", "observation names an unknown atom")
            return None
        return obs
