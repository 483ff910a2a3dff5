"""``portal replay FILE --plot out.png`` (service/episode_plot.py, viz/plot.py): the episode read
back from a real recording (its steps, its belief from the picture channel, its path) and drawn;
one made by ``portal up`` too, and the same without its pictures, as recordings were before."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from portal_service.model.layout import layout_of
from portal_service.service.episode_plot import plot_recording, read_episodes
from portal_service.transport import keys
from portal_service.transport.mcap_reader import Recording
from portal_service.transport.picture_channels import encode_picture
from portal_service.transport.recorder import Recorder
from portal_service.viz import pictures
from portal_service.viz.plot import PlotUnavailable

try:
    from picture_episodes import TEASER_ACTIONS, teaser_episode
except ImportError:  # pragma: no cover - tests imported as a package
    from tests.picture_episodes import TEASER_ACTIONS, teaser_episode

PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture
def teaser_recording(tmp_path, load_scenario) -> Path:
    problem = load_scenario("teaser")
    layout = layout_of(problem)
    views, wire = teaser_episode(problem, layout)
    rec = Recorder("robot1", path=tmp_path / "teaser.mcap").start()
    for key, payload in wire:
        rec.record(key, payload)
    for view in views:
        for picture in pictures(layout, view):
            rec.record(keys.viz_key("robot1", picture.name), encode_picture(picture.message))
    rec.stop()
    return rec.path


def test_the_recording_is_read_back_into_its_steps(teaser_recording):
    (episode,), _recording = read_episodes(teaser_recording)
    views = episode.views()
    assert [v.action for v in views] == TEASER_ACTIONS and episode.robot == "robot1"
    assert [v.stats["iterations"] for v in views] == [11, 12, 13, 14, 15, 16, 17]
    # the belief of every step, from the picture channel: certain once the table was sensed
    assert views[0].belief["cup"] == (("(at cup ktable)", 0.2), ("(at cup desk)", 0.8))
    assert views[3].belief["cup"] == (("(at cup ktable)", 1.0), ("(at cup desk)", 0.0))
    assert [s.position for s in episode.states] == ["hall", "kitchen", "ktable", "ktable", "ktable", "kitchen",
                                                    "kitchen"]


def test_portal_replay_plot_draws_the_episode(portal_cli, teaser_recording, tmp_path):
    out = tmp_path / "plots" / "teaser.png"
    done = portal_cli("replay", str(teaser_recording), "--plot", str(out))
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == f"plot of episode teaser-ep: {out}"
    assert out.read_bytes()[:8] == PNG and out.stat().st_size > 10_000


def test_plot_names_the_install_command_without_matplotlib(teaser_recording, tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "matplotlib", None)  # import matplotlib now fails
    with pytest.raises(PlotUnavailable, match="needs matplotlib, in the bench extra: .*setup.sh bench"):
        plot_recording(teaser_recording, tmp_path / "x.png")
    assert not (tmp_path / "x.png").exists()


def test_a_file_that_is_no_recording_is_refused_in_one_line(portal_cli, tmp_path):
    bad = tmp_path / "not.mcap"
    bad.write_bytes(b"not an mcap file")
    done = portal_cli("replay", str(bad), "--plot", str(tmp_path / "x.png"))
    assert done.returncode == 2 and done.stderr.count("\n") == 1 and str(bad) in done.stderr


def test_a_recording_of_portal_up_is_plotted_and_one_without_pictures_still_replays(portal_cli, tmp_path):
    done = portal_cli("up", "--scenario", "teaser", "--workers", "1", "--iterations", "3",
                      "--out-dir", str(tmp_path), timeout=180)
    assert done.returncode == 0, done.stderr
    (recording,) = tmp_path.glob("*.mcap")
    (episode,), _ = read_episodes(recording)
    views = episode.views()
    assert len(episode.actions) >= 10 and all(set(v.belief) == {"cup"} for v in views)  # the belief picture
    assert all(sum(p for _f, p in v.belief["cup"]) == pytest.approx(1.0) for v in views)
    out = tmp_path / "up.png"
    done = portal_cli("replay", str(recording), "--plot", str(out))
    assert done.returncode == 0, done.stderr
    assert out.read_bytes()[:8] == PNG

    # The same episode as a recording made before the pictures: its raw channels only.
    old = tmp_path / "old" / "before-pictures.mcap"
    old.parent.mkdir()
    rec = Recorder("robot1", path=old).start()
    for message in Recording(recording).messages():
        assert keys.parse_viz_key(message.topic) is None
        rec.record(message.topic, message.data, message.log_time)
    rec.stop()
    assert not [t for t in Recording(old).json_twins() if keys.parse_viz_key(t.topic)]
    (old_episode,), _ = read_episodes(old)
    assert [v.action for v in old_episode.views()] == [v.action for v in views]
    assert all(v.belief == {} for v in old_episode.views())  # no belief recorded then
    done = portal_cli("replay", str(old))
    assert done.returncode == 0 and done.stdout.count("action #") == len(views), done.stderr
    done = portal_cli("replay", str(old), "--verify")
    assert done.returncode == 0 and "verified: all" in done.stdout, done.stdout + done.stderr
    done = portal_cli("replay", str(old), "--plot", str(tmp_path / "old.png"))
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "old.png").read_bytes()[:8] == PNG
