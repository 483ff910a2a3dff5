"""Pictures of an episode: what the robot believes, drawn for Foxglove and for a plot.

:class:`StepView` is what one step knows (the episode loop builds it); :func:`pictures` turns a
step and the problem's :class:`~portal_service.model.layout.Layout` into messages of Foxglove's
well-known schemas; :mod:`.plot` draws a whole episode. This package may import the model and
nothing of the transport or the solvers: sending the messages is the caller's.
"""

from portal_service.viz.pictures import SCHEMAS, Picture, pictures
from portal_service.viz.step_view import StepView, belief_from_feedback

__all__ = ["SCHEMAS", "Picture", "StepView", "belief_from_feedback", "pictures"]
