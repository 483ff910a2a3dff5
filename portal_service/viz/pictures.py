"""Pictures of one step: pure functions from a :class:`~portal_service.model.layout.Layout` and a
:class:`~portal_service.viz.step_view.StepView` to messages of Foxglove's well-known schemas
(``foxglove.SceneUpdate``, ``foxglove.FrameTransform``, ``foxglove.Log``) and two plottable
ones of this project (``portal.Belief``, ``portal.PlanningStats``), as JSON-ready dicts.

Every message is complete (Foxglove's JSON schemas require every field), so it validates against
the published schema as it is. The world frame is ``map`` (the layout's x/y, z up); the robot's
frame is named after the robot and placed by the ``FrameTransform``. The scene's entities, each
replaced by the next step's of the same id: ``map`` (a tile and a label per place, the move
graph's edges), ``robot`` (a box in the robot's frame), ``belief/<entity>`` (a sphere at each
candidate place, its size and colour its probability), ``action`` (the chosen move as an arrow,
the action and the observation as text) and ``plan`` (the plan branch the root chose, as a line
through the places it visits).
"""

from __future__ import annotations

import math
import re
from typing import Any, Iterable, Mapping, NamedTuple

from portal_service.model.layout import Layout
from portal_service.viz.step_view import StepView

WORLD_FRAME = "map"
SCENE, POSE, LOG, BELIEF, STATS = "scene", "pose", "log", "belief", "stats"
# The picture channels (name -> schema name); the transport's keys name the same ones.
SCHEMAS: dict[str, str] = {
    SCENE: "foxglove.SceneUpdate",
    POSE: "foxglove.FrameTransform",
    LOG: "foxglove.Log",
    BELIEF: "portal.Belief",
    STATS: "portal.PlanningStats",
}
# Foxglove's LogLevel values.
INFO, WARNING = 2, 3
WARNING_EVENTS = frozenset({"job_resent", "worker_left", "worker_lost", "planning_in_process",
                            "unexpected_observation"})
TILE = 0.7        # a place's tile, in units of the layout (a move is about one unit)
ROBOT_SIZE = 0.45
BELIEF_MAX_RADIUS = 0.35


_ATOM = re.compile(r"\([^()]*\)")


def candidate_place(layout: Layout, facts: str) -> str | None:
    """The place a candidate's facts (``"(at cup t1)"``, or several atoms in one text) name."""
    return layout.place_in(_ATOM.findall(facts))


class Picture(NamedTuple):
    """One message of one picture channel: its channel name, schema name and JSON-ready body."""

    name: str
    schema: str
    message: dict[str, Any]


def timestamp(stamp: float) -> dict[str, int]:
    """Foxglove's time: whole seconds and nanoseconds."""
    sec = math.floor(stamp)
    nsec = min(int(round((stamp - sec) * 1e9)), 999_999_999)
    return {"sec": int(sec), "nsec": nsec}


def _color(r: float, g: float, b: float, a: float = 1.0) -> dict[str, float]:
    return {"r": round(r, 4), "g": round(g, 4), "b": round(b, 4), "a": round(a, 4)}


def probability_color(p: float) -> dict[str, float]:
    """Pale yellow (unlikely) through orange to red (certain); more opaque the likelier."""
    p = min(max(p, 0.0), 1.0)
    return _color(1.0, 0.9 * (1.0 - p) + 0.1, 0.4 * (1.0 - p), 0.35 + 0.65 * p)


def _pose(x: float = 0.0, y: float = 0.0, z: float = 0.0) -> dict[str, Any]:
    return {"position": {"x": x, "y": y, "z": z}, "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}}


def _yaw_pose(x: float, y: float, z: float, yaw: float) -> dict[str, Any]:
    return {"position": {"x": x, "y": y, "z": z},
            "orientation": {"x": 0.0, "y": 0.0, "z": round(math.sin(yaw / 2), 6), "w": round(math.cos(yaw / 2), 6)}}


def _vec(x: float, y: float, z: float) -> dict[str, float]:
    return {"x": x, "y": y, "z": z}


def _text(x: float, y: float, z: float, text: str, size: float = 12.0,
          color: dict[str, float] | None = None) -> dict[str, Any]:
    return {"pose": _pose(x, y, z), "billboard": True, "font_size": size, "scale_invariant": True,
            "color": color or _color(1.0, 1.0, 1.0), "text": text}


def _line(points: list[tuple[float, float, float]], kind: int, thickness: float,
          color: dict[str, float]) -> dict[str, Any]:
    return {"type": kind, "pose": _pose(), "thickness": thickness, "scale_invariant": False,
            "points": [_vec(*p) for p in points], "color": color, "colors": [], "indices": []}


LINE_STRIP, LINE_LIST = 0, 2


def entity(entity_id: str, stamp: float, frame_id: str = WORLD_FRAME, *, frame_locked: bool = False,
           metadata: Mapping[str, str] | None = None, **primitives: list[dict[str, Any]]) -> dict[str, Any]:
    """A ``foxglove.SceneEntity`` with every primitive list present (empty where not given)."""
    out: dict[str, Any] = {
        "timestamp": timestamp(stamp), "frame_id": frame_id, "id": entity_id, "lifetime": {"sec": 0, "nsec": 0},
        "frame_locked": frame_locked,
        "metadata": [{"key": k, "value": v} for k, v in (metadata or {}).items()],
    }
    for kind in ("arrows", "cubes", "spheres", "cylinders", "lines", "triangles", "texts", "models"):
        out[kind] = primitives.pop(kind, [])
    if primitives:
        raise ValueError(f"unknown primitive lists {sorted(primitives)}")
    return out


def map_entity(layout: Layout, stamp: float) -> dict[str, Any]:
    """The places as tiles with their names, and the move graph's edges as lines."""
    cubes, texts = [], []
    for name, (x, y) in layout.places.items():
        cubes.append({"pose": _pose(x, y, -0.025), "size": _vec(TILE, TILE, 0.05),
                      "color": _color(0.55, 0.6, 0.65, 0.8)})
        texts.append(_text(x, y - TILE / 2, 0.05, name, 11.0, _color(0.9, 0.9, 0.9)))
    points = []
    for a, b in layout.edges:
        (xa, ya), (xb, yb) = layout.places[a], layout.places[b]
        points += [(xa, ya, 0.0), (xb, yb, 0.0)]
    lines = [_line(points, LINE_LIST, 0.04, _color(0.35, 0.4, 0.45, 0.9))] if points else []
    return entity("map", stamp, cubes=cubes, texts=texts, lines=lines)


def robot_entity(view: StepView) -> dict[str, Any]:
    """The robot: a box at the origin of its own frame (which the FrameTransform places)."""
    box = {"pose": _pose(0.0, 0.0, ROBOT_SIZE / 2), "size": _vec(ROBOT_SIZE, ROBOT_SIZE, ROBOT_SIZE),
           "color": _color(0.95, 0.25, 0.25) if view.failed else _color(0.2, 0.45, 0.95)}
    label = _text(0.0, 0.0, ROBOT_SIZE + 0.25, view.robot, 13.0)
    return entity("robot", view.stamp, frame_id=view.robot, frame_locked=True, cubes=[box], texts=[label])


def belief_entities(layout: Layout, view: StepView) -> list[dict[str, Any]]:
    """One entity per hidden entity: a sphere at each candidate's place, sized and coloured by its
    probability, labelled ``<entity> <p>``. Entities are set around the tile's centre so that two
    at one place do not hide each other; a candidate at no place of the layout is left out."""
    out = []
    n = max(len(view.belief), 1)
    for k, (name, candidates) in enumerate(sorted(view.belief.items())):
        angle = 2 * math.pi * k / n
        dx, dy = (0.18 * math.cos(angle), 0.18 * math.sin(angle)) if n > 1 else (0.0, 0.0)
        spheres, texts = [], []
        for facts, p in candidates:
            place = candidate_place(layout, facts)
            if place is None:
                continue
            x, y = layout.places[place]
            r = BELIEF_MAX_RADIUS * math.sqrt(max(p, 0.0)) + 0.03
            spheres.append({"pose": _pose(x + dx, y + dy, r), "size": _vec(2 * r, 2 * r, 2 * r),
                            "color": probability_color(p)})
            texts.append(_text(x + dx, y + dy, 2 * r + 0.15, f"{name} {p:.2f}", 10.0, _color(1.0, 0.85, 0.4)))
        out.append(entity(f"belief/{name}", view.stamp, spheres=spheres, texts=texts,
                          metadata={"entity": name}))
    return out


def plan_places(layout: Layout, start: str | None, plan: Iterable[str]) -> list[str]:
    """The places a plan visits from ``start``: the start, then each move's destination."""
    places = [start] if start is not None else []
    for action in plan:
        move = layout.move_of(action)
        if move is not None:
            if not places:
                places.append(move[0])
            places.append(move[1])
    return places


def _branch_after(view: StepView) -> tuple[str, ...]:
    """The plan branch from the robot's place now: without the executed action when it leads."""
    branch = view.plan_branch
    if branch and _same_action(branch[0], view.action):
        branch = branch[1:]
    return branch


def _same_action(a: str, b: str) -> bool:
    return " ".join(a.strip().strip("()").lower().split()) == " ".join(b.strip().strip("()").lower().split())


def action_entity(layout: Layout, view: StepView) -> dict[str, Any]:
    """The chosen action: an arrow along the move it made (for a move), and the action and its
    observation as text above the robot's place."""
    arrows, texts = [], []
    move = layout.move_of(view.action)
    if move is not None and move[0] in layout.places and move[1] in layout.places:
        (xa, ya), (xb, yb) = layout.places[move[0]], layout.places[move[1]]
        length = math.hypot(xb - xa, yb - ya)
        if length > 0:
            head = min(0.3, length / 2)
            arrows.append({"pose": _yaw_pose(xa, ya, 0.1, math.atan2(yb - ya, xb - xa)),
                           "shaft_length": length - head, "shaft_diameter": 0.06, "head_length": head,
                           "head_diameter": 0.18, "color": _color(0.2, 0.9, 0.4, 0.9)})
    where = view.position if view.position in layout.places else (move[1] if move else None)
    if where is not None:
        x, y = layout.places[where]
        observed = "failed" if view.failed else (view.observation or "nothing")
        texts.append(_text(x, y + 0.5, 1.2, f"{view.seq}: {view.action.strip()} -> {observed}", 12.0,
                           _color(0.6, 1.0, 0.6)))
    return entity("action", view.stamp, arrows=arrows, texts=texts)


def plan_entity(layout: Layout, view: StepView) -> dict[str, Any]:
    """The plan branch the root chose, as a line from the robot's place through the places its
    moves reach (empty when the branch has no move)."""
    places = [p for p in plan_places(layout, view.position, _branch_after(view)) if p in layout.places]
    lines = []
    if len(places) >= 2:
        points = [(*layout.places[p], 0.08) for p in places]
        lines.append(_line(points, LINE_STRIP, 0.08, _color(0.3, 0.85, 1.0, 0.85)))
    return entity("plan", view.stamp, lines=lines,
                  metadata={"actions": " ".join(a.strip() for a in view.plan_branch)[:4096]})


def scene_update(layout: Layout, view: StepView) -> dict[str, Any]:
    """The whole scene of a step (``foxglove.SceneUpdate``): map, robot, belief, action, plan."""
    entities = [map_entity(layout, view.stamp), robot_entity(view), *belief_entities(layout, view),
                action_entity(layout, view), plan_entity(layout, view)]
    return {"deletions": [], "entities": entities}


def frame_transform(layout: Layout, view: StepView) -> dict[str, Any] | None:
    """The robot's pose in the map (``foxglove.FrameTransform``), None when its place is unknown."""
    if view.position is None or view.position not in layout.places:
        return None
    x, y = layout.places[view.position]
    return {"timestamp": timestamp(view.stamp), "parent_frame_id": WORLD_FRAME, "child_frame_id": view.robot,
            "translation": _vec(x, y, 0.0), "rotation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}}


def log_entries(view: StepView) -> list[dict[str, Any]]:
    """``foxglove.Log`` messages: one for the step (the action and what was observed), one per
    event (a warning for a job re-sent, a worker lost, planning in-process, an unexpected
    observation; info otherwise)."""
    observed = "failed" if view.failed else (view.observation or "nothing")
    entries = [(INFO if not view.failed else WARNING, f"step {view.seq}: {view.action.strip()} -> {observed}")]
    for kind, text in view.events:
        entries.append((WARNING if kind in WARNING_EVENTS else INFO, f"{kind}: {text}" if text else kind))
    return [{"timestamp": timestamp(view.stamp), "level": level, "message": message, "name": view.robot,
             "file": view.episode, "line": view.seq} for level, message in entries]


def belief_message(layout: Layout, view: StepView) -> dict[str, Any]:
    """``portal.Belief``: per entity its candidates' places (or facts), probabilities and the most
    likely one, in arrays a plot can index (``entities[0].p[1]``) or filter
    (``entities[:]{name=="cup"}.p[0]``)."""
    entities = []
    for name, candidates in sorted(view.belief.items()):
        labels = []
        for facts, _p in candidates:
            labels.append(candidate_place(layout, facts) or facts)
        probs = [round(p, 6) for _f, p in candidates]
        best = max(range(len(probs)), key=lambda i: (probs[i], -i)) if probs else None
        entities.append({"name": name, "candidates": labels, "facts": [f for f, _p in candidates], "p": probs,
                         "most_likely": labels[best] if best is not None else "",
                         "p_max": probs[best] if best is not None else 0.0})
    return {"timestamp": timestamp(view.stamp), "robot": view.robot, "episode": view.episode, "seq": view.seq,
            "entities": entities}


def stats_message(view: StepView) -> dict[str, Any]:
    """``portal.PlanningStats``: the decision's statistics as one flat object (plot
    ``.iterations``, ``.planner_calls``, ``.seconds``)."""
    out: dict[str, Any] = {"timestamp": timestamp(view.stamp), "robot": view.robot, "episode": view.episode,
                           "seq": view.seq, "failed": view.failed}
    for key, value in sorted(view.stats.items()):
        if key in out:
            continue
        if isinstance(value, float) and not math.isfinite(value):
            continue
        out[key] = value
    return out


def pictures(layout: Layout, view: StepView) -> list[Picture]:
    """Every picture message of one step, in the order they should be sent: scene, pose (when
    the robot's place is known), belief, stats, then the log entries."""
    out = [Picture(SCENE, SCHEMAS[SCENE], scene_update(layout, view))]
    pose = frame_transform(layout, view)
    if pose is not None:
        out.append(Picture(POSE, SCHEMAS[POSE], pose))
    out.append(Picture(BELIEF, SCHEMAS[BELIEF], belief_message(layout, view)))
    out.append(Picture(STATS, SCHEMAS[STATS], stats_message(view)))
    out += [Picture(LOG, SCHEMAS[LOG], entry) for entry in log_entries(view)]
    return out
