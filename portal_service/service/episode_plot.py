"""``portal replay FILE --plot out.png``: a recording read back into the steps of its episodes and
drawn (:func:`portal_service.viz.plot.draw_episode`).

Per step it takes the action and its observation, the planning statistics (``Stats``), the
robot's place (``RobotState``) and the belief: from the ``portal.Belief`` picture channel where
the recording has one, else from serve's ``TaskFeedback``; without either only the map and the
work are drawn. The map is the layout of the recorded problem (``episode_start`` or
``task_start`` names it); where that problem cannot be loaded (a folder since moved, an inline
task) the path is drawn from the ``RobotState`` coordinates alone.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path

from portal_service.errors import ProblemError
from portal_service.model.layout import Layout, layout_of
from portal_service.transport import messages as m
from portal_service.transport import task_messages as tm
from portal_service.transport.errors import TransportError
from portal_service.transport.keys import parse_viz_key
from portal_service.transport.mcap_reader import Recording
from portal_service.transport.task_keys import task_message_type
from portal_service.viz import StepView, belief_from_feedback
from portal_service.viz.plot import PlotUnavailable, draw_episode

log = logging.getLogger(__name__)


@dataclass
class RecordedEpisode:
    """One episode (or task) of a recording, as the plot needs it."""

    episode: str
    robot: str = ""
    start: dict = field(default_factory=dict)  # the episode_start / task_start detail
    start_kind: str = ""
    actions: dict[int, m.Action] = field(default_factory=dict)
    observations: dict[int, m.Observation] = field(default_factory=dict)
    stats: dict[int, dict] = field(default_factory=dict)
    beliefs: dict[int, dict[str, tuple[tuple[str, float], ...]]] = field(default_factory=dict)
    states: list[m.RobotState] = field(default_factory=list)

    def views(self) -> list[StepView]:
        places = {}
        for state in self.states:  # the robot's place after step seq: its last state before seq + 1
            places[state.seq] = state.position
        out = []
        for seq in sorted(self.actions):
            action, obs = self.actions[seq], self.observations.get(seq)
            out.append(StepView(robot=self.robot or "robot", episode=self.episode, seq=seq, stamp=action.stamp,
                                action=action.action, observation=" ".join(obs.facts) if obs else "",
                                failed=bool(obs and obs.failed), belief=self.beliefs.get(seq, {}),
                                stats=self.stats.get(seq, {})))
        return out


def read_episodes(path: str | Path) -> tuple[list[RecordedEpisode], Recording]:
    """The episodes of a recording in the order they started (raises RecordingError for a file
    that is not a recording)."""
    recording = Recording(path)
    episodes: dict[str, RecordedEpisode] = {}

    def of(episode: str) -> RecordedEpisode:
        return episodes.setdefault(episode, RecordedEpisode(episode))

    for record in recording.messages():
        msg, topic = record.message, record.topic
        robot = topic.split("/")[1] if topic.count("/") >= 2 else ""
        if isinstance(msg, m.Event) and msg.kind in ("episode_start", "task_start", "task_resumed"):
            ep = of(msg.episode)
            if not ep.start:
                ep.start, ep.start_kind = dict(msg.detail), msg.kind
            ep.robot = ep.robot or robot
        elif isinstance(msg, m.Action):
            of(msg.episode).actions[msg.seq] = msg
            of(msg.episode).robot = of(msg.episode).robot or robot
        elif isinstance(msg, m.Observation):
            of(msg.episode).observations[msg.seq] = msg
        elif isinstance(msg, m.Stats):
            of(msg.episode).stats[msg.seq] = dict(msg.payload)
        elif isinstance(msg, m.RobotState):
            of(msg.episode).states.append(msg)
        elif msg is None and task_message_type(topic) == "TaskFeedback":
            try:
                feedback = tm.decode_task(record.data, tm.TaskFeedback)
            except TransportError:
                continue
            assert isinstance(feedback, tm.TaskFeedback)
            ep = of(feedback.task)
            ep.beliefs.setdefault(feedback.seq, belief_from_feedback(feedback.belief))
            ep.stats.setdefault(feedback.seq, dict(feedback.stats))
    for twin in recording.json_twins():
        parsed = parse_viz_key(twin.topic)
        if parsed is None or parsed[1] != "belief" or not isinstance(twin.value, dict):
            continue
        value = twin.value
        try:
            belief = {str(e["name"]): tuple((str(f), float(p)) for f, p in zip(e["facts"], e["p"]))
                      for e in value["entities"]}
            ep, seq = of(str(value["episode"])), int(value["seq"])
        except (KeyError, TypeError, ValueError):
            continue
        ep.beliefs[seq] = belief  # the picture is the loop's own belief: it wins over feedback
    started = [ep for ep in episodes.values() if ep.actions]
    return started, recording


def recorded_layout(episode: RecordedEpisode) -> tuple[Layout | None, str | None]:
    """The layout of the episode's problem and the robot's place in its ``:init``, or (None,
    None) when the recording does not name a problem that loads here (the reason is logged)."""
    from portal_service.scenarios.reference import ProblemRef

    detail = episode.start
    if "problem" not in detail or detail.get("inline") or detail.get("kind") == "inline":
        return None, None  # an inline task's files are not recorded
    try:
        problem = ProblemRef.from_record(detail).load()
        layout = layout_of(problem)
        return layout, layout.place_of(problem.task.atoms_of(problem.task.known_init))
    except (ProblemError, KeyError, TypeError, ValueError, TransportError) as exc:
        log.info("episode %s: no layout (%s); drawing the recorded coordinates", episode.episode, exc)
        return None, None


def plot_recording(path: str | Path, out: str | Path) -> tuple[Path, RecordedEpisode, int]:
    """Draw the first episode of a recording to ``out``; returns (the PNG, that episode, how many
    episodes the recording holds). Raises :class:`PlotUnavailable` without matplotlib (naming
    the command that installs it) and ProblemError when the recording holds no episode."""
    episodes, _recording = read_episodes(path)
    if not episodes:
        raise ProblemError(path, "no episode in this recording (no Action was recorded)")
    episode = episodes[0]
    layout, start = recorded_layout(episode)
    points = []
    if layout is not None and start is not None and (not episode.states or episode.states[0].position != start):
        points.append(layout.places[start])  # the robot's first state can precede the recorder
    for state in episode.states:
        xy = layout.places.get(state.position) if layout is not None else None
        points.append(xy if xy is not None else (state.x, state.y))
    try:
        png = draw_episode(out, episode.views(), layout, points,
                           title=f"{episode.robot}: episode {episode.episode} ({len(episode.actions)} steps)")
    except PlotUnavailable as exc:
        from portal_service.evaluation.report import install_command

        raise PlotUnavailable(f"{exc}, in the bench extra: {install_command('bench')}") from None
    return png, episode, len(episodes)
