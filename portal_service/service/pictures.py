"""The pictures of an episode, one call per step: the step loop builds a
:class:`~portal_service.viz.StepView` after every step and hands it to
:meth:`EpisodePictures.step`, which draws it (:func:`portal_service.viz.pictures`, on the
problem's layout) and publishes each message on the robot's picture keys, where the robot's
recorder writes them to its MCAP file and ``portal serve --foxglove`` forwards them live.
"""

from __future__ import annotations

import logging
import time

from portal_service.model.belief import WorldBelief
from portal_service.model.layout import Layout, layout_of
from portal_service.model.problem import Problem
from portal_service.transport.errors import MessageError
from portal_service.transport.picture_channels import PicturePublisher
from portal_service.viz import StepView, pictures

log = logging.getLogger(__name__)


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


class EpisodePictures:
    """Draw and publish one robot's pictures. ``seconds`` and ``bytes_sent`` add up what
    drawing, encoding and sending took, for the overhead figures."""

    def __init__(self, session, robot: str, problem: Problem, layout: Layout | None = None) -> None:
        self.layout = layout if layout is not None else layout_of(problem)
        self.publisher = PicturePublisher(session, robot)
        self.seconds = 0.0

    @property
    def bytes_sent(self) -> int:
        return self.publisher.bytes_sent

    def step(self, view: StepView) -> int:
        """Publish the pictures of one step; returns how many messages went out. A picture that
        cannot be sent (over the size limit) is logged and left out: pictures never stop an
        episode."""
        start = time.perf_counter()
        sent = 0
        for picture in pictures(self.layout, view):
            try:
                self.publisher.publish(picture.name, picture.message)
                sent += 1
            except MessageError as exc:
                log.warning("picture %s of step %d not sent: %s", picture.name, view.seq, exc)
        self.seconds += time.perf_counter() - start
        return sent

    def close(self) -> None:
        self.publisher.close()

    def __enter__(self) -> "EpisodePictures":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
