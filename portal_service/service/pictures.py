"""The pictures of an episode, one call per step: after every step the step loop's ``on_step``
hands its :class:`~portal_service.episode.StepRecord` and the episode's belief to
:meth:`EpisodePictures.after_step`, which builds the step's :class:`~portal_service.viz.StepView`,
draws it (:func:`portal_service.viz.pictures`, on the problem's layout) and publishes each
message on the robot's picture keys, where the robot's recorder writes them to its MCAP file and
``portal serve --foxglove`` forwards them live.

The step's events are what the episode said while the step ran (:meth:`EpisodePictures.note`:
a job re-sent, a worker lost, planning in-process, an observation the model did not expect),
and a ``replan`` when the solver's info says it replanned after the first step. The plan
branch is the solver's ``principal_variation`` (POrTAL's; other solvers name none).
"""

from __future__ import annotations

import logging
import threading
import time
from typing import Mapping

from portal_service.episode import StepRecord
from portal_service.errors import ProblemError
from portal_service.model.belief import WorldBelief
from portal_service.model.layout import Layout, layout_of
from portal_service.model.problem import Problem
from portal_service.transport.errors import MessageError
from portal_service.transport.keys import viz_key
from portal_service.transport.picture_channels import PicturePublisher
from portal_service.viz import StepView, pictures

log = logging.getLogger(__name__)

# The episode's events that are not about one step (its start and end): not in a step's log.
LIFECYCLE_EVENTS = frozenset({"episode_start", "episode_end", "task_start", "task_resumed", "task_end"})
MAX_EVENT_TEXT = 300
MAX_STEP_EVENTS = 32  # events kept for one step's log; more are counted in one line


def belief_of(belief: WorldBelief) -> dict[str, tuple[tuple[str, float], ...]]:
    """Each entity's candidates with their probability under the episode's belief, as a
    :class:`StepView` holds them (empty when the belief holds no world)."""
    if not len(belief):
        return {}
    return {name: tuple((" ".join(facts), p) for facts, p in candidates) for name, candidates in belief.by_entity()}


def position_of(layout: Layout, problem: Problem, belief: WorldBelief) -> str | None:
    """The robot's place in the most likely world's current state (None when the belief holds no
    world)."""
    if not len(belief):
        return None
    _world, state = belief.most_likely()
    return layout.place_of(problem.task.atoms_of(state))


def event_text(detail: Mapping) -> str:
    """An event's detail as one short line: ``key=value`` pairs in their order."""
    parts = []
    for key, value in detail.items():
        if isinstance(value, (list, tuple)):
            value = ",".join(str(v) for v in value)
        parts.append(f"{key}={value}")
    return " ".join(parts)[:MAX_EVENT_TEXT]


def observed_text(observation: str) -> tuple[bool, str]:
    """(failed, the facts seen as one text) of a step record's observation (``"failed"``,
    ``"{}"`` or ``"{(at cup t1), (at plate t1)}"``)."""
    if observation == "failed":
        return True, ""
    return False, " ".join(f.strip() for f in observation.strip().strip("{}").split(", ") if f.strip())


class EpisodePictures:
    """Draw and publish one robot's pictures. ``seconds`` adds up what building, drawing,
    encoding and sending took, ``bytes_sent`` and ``sent`` (messages by key) what went out, for
    the overhead figures and for a recorder told what to expect."""

    def __init__(self, session, robot: str, problem: Problem, layout: Layout | None = None,
                 episode: str = "") -> None:
        self.problem = problem
        self.robot = robot
        self.episode = episode
        if layout is None:
            try:
                layout = layout_of(problem)
            except ProblemError as exc:  # a malformed layout.toml: the episode runs, undrawn
                log.warning("no pictures for robot %s: %s", robot, exc)
        self.layout = layout
        self.publisher = PicturePublisher(session, robot)
        self.seconds = 0.0
        self.sent: dict[str, int] = {}
        self._events: list[tuple[str, str]] = []
        self._events_lost = 0
        self._lock = threading.Lock()  # note() may come from another thread than after_step()

    @property
    def bytes_sent(self) -> int:
        return self.publisher.bytes_sent

    def figures(self) -> dict:
        """Messages and bytes sent, and the seconds spent on them."""
        return {"messages": sum(self.sent.values()), "bytes": self.bytes_sent, "seconds": round(self.seconds, 4)}

    def note(self, kind: str, detail: Mapping) -> None:
        """An event of the step under way; it goes into that step's log."""
        if kind in LIFECYCLE_EVENTS:
            return
        with self._lock:
            if len(self._events) < MAX_STEP_EVENTS:
                self._events.append((kind, event_text(detail)))
            else:
                self._events_lost += 1

    def _take_events(self) -> tuple[tuple[str, str], ...]:
        with self._lock:
            events, lost = self._events, self._events_lost
            self._events, self._events_lost = [], 0
        if lost:
            events.append(("events", f"{lost} more events in this step"))
        return tuple(events)

    def view_of(self, record: StepRecord, belief: WorldBelief, seq: int | None = None,
                stamp: float | None = None) -> StepView:
        """The :class:`StepView` of a step just done (``seq``: the action's, default the step's
        number), with the events noted since the last one."""
        failed, observation = observed_text(record.observation)
        events = self._take_events()
        if record.info.get("replanned") is True and record.step > 1:
            events += (("replan", event_text({"replans": record.info.get("replans", "")})),)
        stats = {k: v for k, v in record.info.items() if isinstance(v, (int, float, str, bool))}
        branch = record.info.get("principal_variation", ())
        return StepView(robot=self.robot, episode=self.episode, seq=record.step if seq is None else seq,
                        stamp=time.time() if stamp is None else stamp, action=record.action,
                        observation=observation, failed=failed, belief=belief_of(belief),
                        position=position_of(self.layout, self.problem, belief) if self.layout else None,
                        plan_branch=tuple(str(a) for a in branch) if isinstance(branch, (list, tuple)) else (),
                        stats=stats, events=events)

    def after_step(self, record: StepRecord, belief: WorldBelief, seq: int | None = None) -> int:
        """Build, draw and publish the pictures of the step just done; how many messages went
        out. Pictures are for looking at: whatever goes wrong drawing them is logged, and the
        episode goes on."""
        start = time.perf_counter()
        try:
            if self.layout is None:
                self._take_events()
                return 0
            view = self.view_of(record, belief, seq)
        except Exception:  # a picture must never end an episode; the log says what failed
            log.exception("robot %s: no pictures for step %d", self.robot, record.step)
            return 0
        finally:
            self.seconds += time.perf_counter() - start
        return self.step(view)

    def step(self, view: StepView) -> int:
        """Publish the pictures of one step; returns how many messages went out. A picture that
        cannot be sent (over the size limit) is logged and left out: pictures never stop an
        episode."""
        start = time.perf_counter()
        sent = 0
        for picture in pictures(self.layout, view):
            try:
                self.publisher.publish(picture.name, picture.message)
            except MessageError as exc:
                log.warning("picture %s of step %d not sent: %s", picture.name, view.seq, exc)
                continue
            sent += 1
            key = viz_key(self.robot, picture.name)
            self.sent[key] = self.sent.get(key, 0) + 1
        self.seconds += time.perf_counter() - start
        return sent

    def close(self) -> None:
        self.publisher.close()

    def __enter__(self) -> "EpisodePictures":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
