"""A benchmark's planner label is read the same way where planners run and where docs are made."""

import pytest

from bench.expected_steps import parse_contender
from bench.labels import label_parts
from bench.limit_doc import planner_of


def test_label_parts_splits_name_iterations_and_settings():
    assert label_parts("ffreplan") == ("ffreplan", "", "")
    assert label_parts("portal:100") == ("portal", "100", "")
    assert label_parts("portal:25:approx=siblings,choose=value") == ("portal", "25", "approx=siblings,choose=value")


def test_parse_contender_types_the_settings_and_rejects_bad_iterations():
    c = parse_contender("pomcp:100:rollout=plan")
    assert (c.algo, c.iterations, c.settings["rollout"]) == ("pomcp", 100, "plan")
    assert parse_contender("ffreplan").iterations is None
    with pytest.raises(ValueError, match="whole number"):
        parse_contender("portal:many")


def test_planner_of_drops_only_settings_that_change_no_decision():
    assert planner_of("portal:100:choose=value") == "portal:100:choose=value"
    assert planner_of("hindsight:1:samples=16,distances=states") == "hindsight:1:samples=16"
