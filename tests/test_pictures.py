"""Pictures of a step (viz/pictures.py) and their recording (transport/recorder.py): the messages
follow Foxglove's published JSON schemas, say what the step knew, and come back out of a real
MCAP file as they were sent, over a real Zenoh session too."""

from __future__ import annotations

import json
import math

import pytest
from child_process import wait_until
from mcap.reader import make_reader
from schema_check import schema_errors

from portal_service.model.layout import layout_of
from portal_service.service.pictures import EpisodePictures
from portal_service.service.processes import free_port
from portal_service.transport import keys
from portal_service.transport import messages as m
from portal_service.transport import session as s
from portal_service.transport.mcap_reader import Recording
from portal_service.transport.picture_channels import encode_picture, schema_of
from portal_service.transport.recorder import Recorder
from portal_service.viz import SCHEMAS, StepView, belief_from_feedback, pictures
from portal_service.viz.pictures import frame_transform, plan_places, probability_color, scene_update

ROBOT = "robot1"


def teaser_view(**changes) -> StepView:
    fields = dict(robot=ROBOT, episode="ep1", seq=2, stamp=1_800_000_000.25, action="(move start hall)",
                  observation="", failed=False,
                  belief={"cup": (("(at cup ktable)", 0.2), ("(at cup desk)", 0.8))}, position="hall",
                  plan_branch=("(move start hall)", "(move hall kitchen)", "(sense kitchen)",
                               "(move kitchen corridor1)"),
                  stats={"iterations": 10, "planner_calls": 3, "seconds": 0.25, "value": -23.8},
                  events=(("job_resent", "job 4 went to w2"), ("replan", "")))
    fields.update(changes)
    return StepView(**fields)


@pytest.fixture(scope="module")
def teaser_layout(load_scenario):
    return layout_of(load_scenario("teaser"))


def by_id(scene):
    return {e["id"]: e for e in scene["entities"]}


def test_channel_names_and_schemas_are_the_transports(teaser_layout):
    assert SCHEMAS == keys.VIZ_CHANNELS
    names = {p.name for p in pictures(teaser_layout, teaser_view())}
    assert names == set(keys.VIZ_CHANNELS)


@pytest.mark.parametrize("scenario", ["teaser", "office", "ward"])
def test_every_picture_follows_its_published_schema(load_scenario, scenario):
    problem = load_scenario(scenario)
    layout = layout_of(problem)
    belief = {e.name: tuple((" ".join(c.facts), c.p) for c in e.candidates) for e in problem.uncertainty.entities}
    start = layout.place_of(problem.task.atoms_of(problem.task.known_init))
    move = next(a for a, (frm, _to) in layout.moves.items() if frm == start)
    view = teaser_view(action=move, position=layout.moves[move][1], belief=belief, plan_branch=(move,))
    for picture in pictures(layout, view):
        assert picture.schema == keys.VIZ_CHANNELS[picture.name]
        message = json.loads(encode_picture(picture.message))  # what goes on the wire
        assert schema_errors(message, schema_of(picture.schema)) == [], picture.name


def test_the_scene_shows_the_map_the_robot_its_belief_action_and_plan(teaser_layout):
    view = teaser_view()
    entities = by_id(scene_update(teaser_layout, view))
    assert set(entities) == {"map", "robot", "belief/cup", "action", "plan"}
    tiles = entities["map"]
    assert len(tiles["cubes"]) == len(tiles["texts"]) == len(teaser_layout.places)
    assert {t["text"] for t in tiles["texts"]} == set(teaser_layout.places)
    assert len(tiles["lines"][0]["points"]) == 2 * len(teaser_layout.edges)
    robot = entities["robot"]
    assert robot["frame_id"] == ROBOT and robot["frame_locked"] and robot["texts"][0]["text"] == ROBOT
    # one sphere per candidate, at its place; the likelier one larger and more opaque
    spheres = entities["belief/cup"]["spheres"]
    at = {(round(sp["pose"]["position"]["x"], 6), round(sp["pose"]["position"]["y"], 6)): sp for sp in spheres}
    ktable, desk = at[teaser_layout.places["ktable"]], at[teaser_layout.places["desk"]]
    assert desk["size"]["x"] > ktable["size"]["x"] and desk["color"]["a"] > ktable["color"]["a"]
    assert sorted(t["text"] for t in entities["belief/cup"]["texts"]) == ["cup 0.20", "cup 0.80"]
    # the chosen move as an arrow from start towards hall, one unit long
    arrow = entities["action"]["arrows"][0]
    assert arrow["pose"]["position"]["x"] == teaser_layout.places["start"][0]
    assert math.isclose(arrow["shaft_length"] + arrow["head_length"],
                        math.dist(teaser_layout.places["start"], teaser_layout.places["hall"]))
    assert entities["action"]["texts"][0]["text"] == "2: (move start hall) -> nothing"
    # the plan branch after the executed action: hall, kitchen, corridor1
    points = [(p["x"], p["y"]) for p in entities["plan"]["lines"][0]["points"]]
    assert points == [teaser_layout.places[p] for p in ("hall", "kitchen", "corridor1")]


def test_a_step_without_a_move_or_a_plan(teaser_layout):
    entities = by_id(scene_update(teaser_layout, teaser_view(action="(sense hall)", plan_branch=(), failed=True)))
    assert entities["action"]["arrows"] == [] and entities["plan"]["lines"] == []
    assert entities["action"]["texts"][0]["text"].endswith("-> failed")
    assert entities["robot"]["cubes"][0]["color"]["r"] > 0.9  # a failed step shows a red robot
    assert plan_places(teaser_layout, "kitchen", ["(sense kitchen)", "(move kitchen hall)"]) == ["kitchen", "hall"]


def test_pose_log_belief_and_stats(teaser_layout):
    view = teaser_view()
    pose = frame_transform(teaser_layout, view)
    assert pose["parent_frame_id"] == "map" and pose["child_frame_id"] == ROBOT
    assert (pose["translation"]["x"], pose["translation"]["y"]) == teaser_layout.places["hall"]
    assert pose["timestamp"] == {"sec": 1_800_000_000, "nsec": 250_000_000}
    assert frame_transform(teaser_layout, teaser_view(position=None)) is None
    assert "pose" not in {p.name for p in pictures(teaser_layout, teaser_view(position=None))}
    got = {p.name: [] for p in pictures(teaser_layout, view)}
    for p in pictures(teaser_layout, view):
        got[p.name].append(p.message)
    logs = got["log"]
    assert [(entry["level"], entry["message"]) for entry in logs] == [
        (2, "step 2: (move start hall) -> nothing"), (3, "job_resent: job 4 went to w2"), (2, "replan")]
    assert all(entry["name"] == ROBOT and entry["line"] == 2 for entry in logs)
    (belief,) = got["belief"]
    assert belief["entities"] == [{"name": "cup", "candidates": ["ktable", "desk"],
                                   "facts": ["(at cup ktable)", "(at cup desk)"], "p": [0.2, 0.8],
                                   "most_likely": "desk", "p_max": 0.8}]
    (stats,) = got["stats"]
    assert stats["iterations"] == 10 and stats["planner_calls"] == 3 and stats["seconds"] == 0.25
    assert stats["seq"] == 2 and stats["failed"] is False


def test_probability_colours_run_from_pale_to_red():
    low, high = probability_color(0.0), probability_color(1.0)
    assert low["g"] > high["g"] and low["a"] < high["a"] and high["r"] == 1.0


def test_belief_from_feedback_reads_what_serve_sends():
    assert belief_from_feedback({"cup": ("0.2000 (at cup ktable)", "0.8000 (at cup desk)", "junk")}) == {
        "cup": (("(at cup ktable)", 0.2), ("(at cup desk)", 0.8))}


def test_a_step_view_refuses_what_is_not_a_step():
    with pytest.raises(ValueError):
        teaser_view(seq=-1)
    with pytest.raises(ValueError):
        teaser_view(belief={"cup": (("(at cup desk)", float("nan")),)})


# ---- recording ---------------------------------------------------------------------------------


def test_pictures_are_recorded_on_channels_with_their_schemas(tmp_path, teaser_layout):
    rec = Recorder(ROBOT, path=tmp_path / "p.mcap").start()
    sent = []
    for seq in (1, 2):
        for picture in pictures(teaser_layout, teaser_view(seq=seq, stamp=1_800_000_000.0 + seq)):
            payload = encode_picture(picture.message)
            rec.record(keys.viz_key(ROBOT, picture.name), payload)
            sent.append((keys.viz_key(ROBOT, picture.name), payload))
    rec.record(keys.viz_key(ROBOT, "log"), b"\x92not json")  # recorded raw and counted
    state = m.RobotState(seq=0, episode="ep1", position="hall", x=1.0, y=0.0, holding=(), stamp=1.0)
    rec.record(keys.state_key(ROBOT), state.encode())
    stats = rec.stop()
    assert stats.pictures == len(sent) and stats.undecodable == 1 and stats.written == len(sent) + 2

    recording = Recording(rec.path)
    pictures_back = [t for t in recording.json_twins() if "/viz/" in t.topic]
    assert [(t.topic, json.dumps(t.value, separators=(",", ":"), ensure_ascii=False).encode())
            for t in pictures_back] == sent
    for twin in pictures_back:
        name = twin.topic.rsplit("/", 1)[1]
        assert twin.schema_name == keys.VIZ_CHANNELS[name] and twin.schema == schema_of(twin.schema_name)
        stamp = twin.value["timestamp"] if name != "scene" else twin.value["entities"][0]["timestamp"]
        assert twin.publish_time == stamp["sec"] * 10**9 + stamp["nsec"]
    # the raw channels are what they were: the state decodes, the bad picture is raw bytes
    raw = list(recording.messages())
    assert [r.message for r in raw if r.topic == keys.state_key(ROBOT)] == [state]
    assert [r.data for r in raw if r.topic == keys.viz_key(ROBOT, "log")] == [b"\x92not json"]
    # the official reader sees the picture channels as JSON with a jsonschema schema
    with open(rec.path, "rb") as fh:
        summary = make_reader(fh).get_summary()
    picture_channels = [c for c in summary.channels.values() if "/viz/" in c.topic and c.message_encoding == "json"]
    assert {c.topic for c in picture_channels} == {keys.viz_key(ROBOT, n) for n in keys.VIZ_CHANNELS}
    assert all(summary.schemas[c.schema_id].encoding == "jsonschema" for c in picture_channels)


def test_episode_pictures_reach_a_recorder_over_zenoh(tmp_path, teaser_layout, load_scenario):
    port = free_port()
    hub = s.open_session(s.hub_options(port))
    member = s.open_session(s.ZenohOptions(connect=(f"tcp/127.0.0.1:{port}",)))
    try:
        rec = Recorder(ROBOT, hub, path=tmp_path / "z.mcap", flush_interval=0.2).start()
        try:
            with EpisodePictures(member, ROBOT, load_scenario("teaser"), teaser_layout) as episode:
                probe = member.declare_publisher(keys.viz_key(ROBOT, "scene"))
                assert wait_until(lambda: probe.matching_status.matching, 10)  # the recorder's subscription
                probe.undeclare()
                per_step = [episode.step(teaser_view(seq=seq)) for seq in range(1, 4)]
            assert per_step == [7, 7, 7]  # scene, pose, belief, stats, three log entries
            assert wait_until(lambda: rec.stats().pictures == sum(per_step), 10)
        finally:
            rec.stop()
    finally:
        s.close_session(member)
        s.close_session(hub)
    scenes = [t.value for t in Recording(rec.path).json_twins() if t.topic == keys.viz_key(ROBOT, "scene")]
    assert [by_id(scene)["action"]["texts"][0]["text"][:2] for scene in scenes] == ["1:", "2:", "3:"]


def test_viz_imports_neither_the_transport_nor_the_solvers():
    import subprocess
    import sys

    code = ("import json, sys, portal_service.viz, portal_service.viz.plot; "
            "print(json.dumps(sorted({m.split('.')[1] for m in sys.modules if m.startswith('portal_service.')})))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    layers = json.loads(done.stdout)
    assert "transport" not in layers and "solvers" not in layers and "service" not in layers, layers


# ---- the step loop's side: a StepRecord and the episode's belief become a StepView -------------


def test_a_step_record_becomes_the_view_of_its_step(load_scenario):
    from portal_service.episode import StepRecord
    from portal_service.model.belief import WorldBelief
    from portal_service.model.observation import ObservationModel
    from portal_service.model.simulator import Simulator

    problem = load_scenario("teaser")
    sim = Simulator(problem)
    belief = WorldBelief(problem, ObservationModel(sim))
    port = free_port()
    hub = s.open_session(s.hub_options(port))
    try:
        with EpisodePictures(hub, ROBOT, problem, episode="ep7") as episode:
            world = next(w for w, _p, _s in problem.iter_worlds()
                         if "(at cup ktable)" in problem.task.atoms_of(problem.initial_state(w)))
            state = problem.initial_state(world)
            for name in ("(move start hall)", "(move hall kitchen)", "(move kitchen ktable)", "(sense ktable)"):
                step = sim.step(state, problem.task.action_index[name])
                belief.update(problem.task.action_index[name], step.observation)
                state = step.state
            episode.note("episode_start", {"seed": 1})  # not a step's event
            episode.note("job_resent", {"job_id": "ep7-3", "worker": "w2", "why": "timeout"})
            episode.note("unexpected_observation", {"seq": 4, "unknown_atoms": ("(at cup moon)", "(x)")})
            info = {"iterations": 12, "seconds": 0.5, "replanned": True, "replans": 2,
                    "principal_variation": ("(sense ktable)", "(grab cup ktable)")}
            view = episode.view_of(StepRecord(4, "(sense ktable)", "{(at cup ktable)}", info), belief, stamp=5.0)
            assert (view.robot, view.episode, view.seq, view.stamp) == (ROBOT, "ep7", 4, 5.0)
            assert (view.action, view.observation, view.failed) == ("(sense ktable)", "(at cup ktable)", False)
            assert view.position == "ktable"
            assert view.belief["cup"] == (("(at cup ktable)", 1.0), ("(at cup desk)", 0.0))
            assert view.plan_branch == ("(sense ktable)", "(grab cup ktable)")
            assert view.stats == {"iterations": 12, "seconds": 0.5, "replanned": True, "replans": 2}
            assert view.events == (("job_resent", "job_id=ep7-3 worker=w2 why=timeout"),
                                   ("unexpected_observation", "seq=4 unknown_atoms=(at cup moon),(x)"),
                                   ("replan", "replans=2"))
            # the events went with their step; a failed step of a solver with no branch
            view = episode.view_of(StepRecord(5, "(grab cup desk)", "failed", {"replanned": False}), belief, stamp=6.0)
            assert view.failed and view.observation == "" and view.events == () and view.plan_branch == ()
            first = episode.view_of(StepRecord(1, "(move start hall)", "{}", {"replanned": True}), belief)
            assert first.events == ()  # the first plan is no replan
            assert episode.after_step(StepRecord(6, "(grab cup ktable)", "{}", info), belief) == 6
            assert episode.figures()["messages"] == 6 and sum(episode.sent.values()) == 6
            assert episode.sent[keys.viz_key(ROBOT, "scene")] == 1
    finally:
        s.close_session(hub)
