"""POrTAL (Algorithm 1) and FF-Replan: hand-computed tree values, determinism, and episodes."""

from __future__ import annotations

import numpy as np
import pytest

from portal_service import scenarios
from portal_service.model.problem import Problem, ProblemFiles
from portal_service.model.simulator import Simulator
from portal_service.planning.fast_downward import FastDownward
from portal_service.runner import run_episode
from portal_service.solvers.base import Budget, Context
from portal_service.solvers.portal import ActionNode, ObservationNode, Portal, PortalSettings
from portal_service.testing.planners import JobQueue
from conftest import sense_grab_domain, write_problem

TINY_DOMAIN = sense_grab_domain("tiny")
# s is joined to t1 and t2 (not to each other); the cup is at t1 or t2, 50/50.
TINY_PROBLEM = """
(define (problem tiny) (:domain tiny)
  (:objects s t1 t2 - cell cup - item)
  (:init (robot-at s) (hand-empty) (connected s t1) (connected t1 s) (connected s t2) (connected t2 s))
  (:goal (holding cup)))
"""
TINY_UNCERTAINTY = """
[[entity]]
name = "cup"
candidates = [{ facts = ["(at cup t1)"], p = 0.5 }, { facts = ["(at cup t2)"], p = 0.5 }]
[[observe]]
action = "sense"
reveals = ["(at ?x ?c)"]
"""


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    folder = write_problem(tmp_path_factory.mktemp("tiny"), TINY_DOMAIN, TINY_PROBLEM, TINY_UNCERTAINTY)
    return Problem(ProblemFiles.folder(folder))


def _portal(problem: Problem, seed: int = 0, **settings) -> Portal:
    sim = Simulator(problem)
    ctx = Context(problem, sim, FastDownward(problem), np.random.default_rng(seed))
    return Portal(PortalSettings(**settings), ctx, Budget(iterations=1))


def _two_worlds_root(portal: Portal, problem: Problem) -> tuple[int, ObservationNode]:
    """A root holding one particle of each world (cup at t1, cup at t2); returns (s1, root)."""
    root = ObservationNode(None, None, 0, meaningful=True)
    root.belief.add(problem.initial_state(0))
    root.belief.add(problem.initial_state(1))
    portal.root = root
    return problem.initial_state(0), root


def test_traverse_and_rollout_match_hand_computed_values(tiny):
    portal = _portal(tiny, approx="siblings")
    task = tiny.task
    s1, s2 = tiny.initial_state(0), tiny.initial_state(1)  # cup at t1, cup at t2
    root = ObservationNode(None, None, 0, meaningful=True)
    root.belief.add(s1)
    root.belief.add(s2)
    portal.root = root
    move_t1 = task.action_index["(move s t1)"]
    sense_t1 = task.action_index["(sense t1)"]

    # Iteration 1, particle s1: the root is meaningful and Expand(1, 0) holds (0 < 1/2), so the
    # plan (move s t1, sense t1, grab cup t1) is inserted. Both particles move to t1 (one
    # observation); sense t1 splits them: "cup at t1" (the plan's, value -1 after the grab)
    # and "nothing" (meaningful; Approx = mean of valued siblings = -1).
    # V(sense) = -1 + 1/2 (-1) + 1/2 (-1) = -2; V(move) = -1 + V(after move) = -3.
    portal.traverse(s1, root)
    ha0 = root.children[move_t1]
    after_move = ha0.children[0]
    ha1 = after_move.children[sense_t1]
    seen = next(n for o, n in ha1.children.items() if o != 0)
    empty = ha1.children[0]
    assert (root.n, root.n_sim) == (1, 1)
    assert ha0.n == 0 and ha0.value == pytest.approx(-3.0)
    assert ha1.value == pytest.approx(-2.0)
    assert seen.value == pytest.approx(-1.0) and not seen.meaningful
    assert empty.value == pytest.approx(-1.0) and empty.meaningful and not empty.children
    assert root.value == pytest.approx(-3.0)

    # Iteration 2, particle s2: Expand(2, 1) fails (1 < 1 is false), so UCT takes the only
    # action; at the meaningful "nothing" node Expand(1, 0) holds and the 4-step plan from t1
    # (move t1 s, move s t2, sense t2, grab) is inserted: V(nothing) = -4.
    # V(sense) = -1 + 1/2 (-1) + 1/2 (-4) = -3.5; V(move) = -4.5 = the policy's expected cost.
    portal.traverse(s2, root)
    assert (root.n, root.n_sim) == (2, 1)
    assert ha0.n == 1 and ha1.n == 1 and after_move.n == 1
    assert (empty.n, empty.n_sim) == (1, 1)
    assert empty.value == pytest.approx(-4.0)
    assert ha1.value == pytest.approx(-3.5)
    assert ha0.value == pytest.approx(-4.5)
    assert root.value == pytest.approx(-4.5)


def test_approx_plan_values_the_leaf_where_the_plan_failed_by_a_plan_from_it(tiny):
    portal = _portal(tiny)  # the default, approx="plan"
    assert portal.settings.approx == "plan"
    s1, root = _two_worlds_root(portal, tiny)
    # Iteration 1, particle s1, as in the test above, but the "nothing" leaf after sense t1 is
    # valued by a plan from its particle (the cup is at t2): move t1 s, move s t2, sense t2,
    # grab = 4 steps, so V(nothing) = -4 at once, not the plan's own -1.
    # V(sense) = -1 + 1/2 (-1) + 1/2 (-4) = -3.5; V(move) = -4.5, already the exact value.
    portal.traverse(s1, root)
    ha0 = root.children[tiny.task.action_index["(move s t1)"]]
    ha1 = ha0.children[0].children[tiny.task.action_index["(sense t1)"]]
    empty = ha1.children[0]
    assert empty.value == pytest.approx(-4.0) and empty.meaningful and not empty.children
    assert not empty.valued  # a guess: Expand will still plan from it
    assert ha1.value == pytest.approx(-3.5)
    assert ha0.value == pytest.approx(-4.5) and root.value == pytest.approx(-4.5)
    assert portal.stats["approx_plans"] == 1


def test_approx_plan_with_a_pool_revalues_the_leaf_when_its_plan_returns(tiny):
    """Pipelined (a pool, ``pipeline`` on): the leaf holds the siblings' mean until its plan is
    back, then gets the same value the synchronous search gives it at once."""
    queue = JobQueue(tiny)
    ctx = Context(tiny, Simulator(tiny), queue, np.random.default_rng(0))
    portal = Portal(PortalSettings(pipeline=True), ctx, Budget(seconds=1.0))
    assert portal._pipelined()
    s1, root = _two_worlds_root(portal, tiny)
    portal.traverse(s1, root)
    assert queue.pending == [s1] and not root.children  # the root's plan is out

    portal.pipeline.collect(queue.collect())  # the plan is rolled out; the failed-sense leaf's job goes out
    ha0 = root.children[tiny.task.action_index["(move s t1)"]]
    ha1 = ha0.children[0].children[tiny.task.action_index["(sense t1)"]]
    empty = ha1.children[0]
    assert queue.pending == [max(empty.belief.items(), key=lambda item: item[1])[0]]
    # Meanwhile Approx is the siblings' mean (-1): V(sense) = -2, V(move) = -3, as with "siblings".
    assert empty.value == pytest.approx(-1.0) and ha1.value == pytest.approx(-2.0)
    assert root.value == pytest.approx(-3.0) and portal.stats["approx_plans"] == 0

    portal.pipeline.collect(queue.collect())  # the leaf's plan: 4 steps from t1 to the cup at t2
    assert empty.value == pytest.approx(-4.0) and not empty.valued and not empty.children
    assert ha1.value == pytest.approx(-3.5)
    assert ha0.value == pytest.approx(-4.5) and root.value == pytest.approx(-4.5)
    assert portal.stats["approx_plans"] == 1 and queue.pending == []


def _move_to_t1(portal: Portal, tiny) -> tuple[ObservationNode, ActionNode, ObservationNode]:
    """A root of 3 particles with the cup at t1 and 1 with it at t2, and its move to t1, which
    observes nothing: (root, the move, its one child, which holds both worlds)."""
    root = ObservationNode(None, None, 0, meaningful=True)
    root.belief.add(tiny.initial_state(0), 3)
    root.belief.add(tiny.initial_state(1), 1)
    portal.root = root
    ha = portal._insert_action_node(root, tiny.task.action_index["(move s t1)"], planned=None)
    (leaf,) = ha.children.values()
    return root, ha, leaf


def _leaf_value_after_moving_to_t1(tiny, seed: int, **settings) -> float:
    """Approx's value of the leaf after the move to t1 (see _move_to_t1)."""
    portal = _portal(tiny, seed, **settings)
    root, ha, leaf = _move_to_t1(portal, tiny)
    portal.leaves.plans(root, ha, None)
    return leaf.value


def test_approx_particle_mode_or_a_sampled_particle(tiny):
    # From t1: sense, grab (2) with the cup at t1; back through s to t2, sense, grab (4) otherwise.
    assert {_leaf_value_after_moving_to_t1(tiny, seed) for seed in range(20)} == {-2.0}  # the mode's
    sampled = [_leaf_value_after_moving_to_t1(tiny, seed, approx_particle="sample") for seed in range(40)]
    assert set(sampled) == {-2.0, -4.0}
    assert sampled == [_leaf_value_after_moving_to_t1(tiny, seed, approx_particle="sample") for seed in range(40)]
    assert sum(sampled) / len(sampled) == pytest.approx(-2.5, abs=0.4)  # the belief's mean, 3:1
    with pytest.raises(ValueError, match="approx_particle"):
        PortalSettings(approx_particle="mean")


def test_approx_samples_average_several_drawn_particles(tiny):
    # Each value is the mean of 8 plans of 2 or 4 steps: -2 - m/4 for the m draws of the cup at t2.
    one = [_leaf_value_after_moving_to_t1(tiny, seed, approx_particle="sample") for seed in range(40)]
    eight = [_leaf_value_after_moving_to_t1(tiny, seed, approx_particle="sample", approx_samples=8)
             for seed in range(40)]
    assert all((v * 4).is_integer() and -4.0 <= v <= -2.0 for v in eight)
    assert len(set(eight)) > 2  # means, not single plans
    assert sum(eight) / len(eight) == pytest.approx(-2.5, abs=0.2)
    assert np.var(eight) < np.var(one) / 2  # about 1/8 of it
    with pytest.raises(ValueError, match="approx_samples"):
        PortalSettings(approx_samples=2)  # the mode is one particle
    with pytest.raises(ValueError, match="approx_samples"):
        PortalSettings(approx_particle="sample", approx_samples=0)


def test_approx_samples_with_a_pool_value_the_leaf_once_every_plan_is_back(tiny):
    """Pipelined, the leaf keeps the siblings' mean until all its drawn particles' plans return,
    then gets their mean, as the synchronous search gives it at once."""
    queue = JobQueue(tiny)
    ctx = Context(tiny, Simulator(tiny), queue, np.random.default_rng(3))
    portal = Portal(PortalSettings(approx_particle="sample", approx_samples=4, pipeline=True), ctx,
                    Budget(seconds=1.0))
    root, ha, leaf = _move_to_t1(portal, tiny)
    assert portal.leaves.plans(root, ha, None) == set()  # nothing cached: every draw is out
    assert 1 <= len(queue.pending) <= 2 and leaf.value == 0.0  # distinct states, each sent once
    waiting = [e for estimates in portal.pipeline.leaf_waiting.values() for e in estimates]
    assert len(waiting) == 4 and {id(e) for e in waiting} == {id(waiting[0])}  # one estimate, 4 plans
    portal.pipeline.collect(queue.collect())
    assert portal.pipeline.leaf_waiting == {}
    assert leaf.value == pytest.approx(-3.0)  # seed 3 draws the cup at t2 twice in four: (2 + 2 + 4 + 4) / 4
    assert portal.stats["approx_plans"] == 1
    # The same draws, synchronously: the same mean.
    assert leaf.value == _leaf_value_after_moving_to_t1(tiny, 3, approx_particle="sample", approx_samples=4)


def test_choose_takes_the_best_value_or_the_most_visited_action(tiny):
    def root_with(portal):
        root = ObservationNode(None, None, 0, meaningful=True)
        for action, (n, value) in {0: (3, -10.0), 1: (9, -12.0), 2: (9, -11.0), 3: (0, -5.0)}.items():
            root.children[action] = ActionNode(root, action)
            root.children[action].n, root.children[action].value = n, value
        portal.root = root

    by_value, by_visits = _portal(tiny, choose="value"), _portal(tiny)
    assert by_visits.settings.choose == "visits"  # the default
    root_with(by_value)
    root_with(by_visits)
    assert by_value._choose() == 3  # never tried by UCT, valued only by a plan: the paper picks it
    assert by_visits._choose() == 2  # 9 visits, and -11 beats the other 9-visit action's -12
    with pytest.raises(ValueError, match="choose"):
        PortalSettings(choose="first")


def test_principal_variation_follows_the_most_visited_path_from_the_chosen_action():
    from portal_service.solvers.portal_tree import principal_variation

    def node(parent, n):
        h = ObservationNode(parent, None, 0, meaningful=True)
        h.n = n
        return h

    def act(h, a, n):
        ha = ActionNode(h, a)
        ha.n = n
        h.children[a] = ha
        return ha

    root = node(None, 20)
    a0, a1 = act(root, 0, 12), act(root, 1, 8)
    rare, often = node(a0, 2), node(a0, 10)  # a0's outcomes: the second is the more visited
    a0.children = {5: rare, 6: often}
    act(rare, 7, 2)
    act(often, 2, 3)
    deeper = act(often, 3, 7)
    deeper.children = {0: node(deeper, 7)}  # a leaf: the path ends after action 3
    b = node(a1, 8)
    a1.children = {0: b}
    act(b, 4, 8)
    assert principal_variation(root) == (0, 3)
    assert principal_variation(root, first=1) == (1, 4)  # from the action chosen
    assert principal_variation(root, first=9) == (0, 3)  # not a child: the most visited
    assert principal_variation(root, length=1) == (0,)
    act(root, 8, 12)  # as visited as a0, inserted later: a0 stays first
    assert principal_variation(root)[0] == 0
    root.terminal = True
    assert principal_variation(root) == ()


def test_portal_names_its_principal_variation_without_changing_its_choice(tiny, monkeypatch):
    import portal_service.solvers.portal as portal_module

    portal = _portal(tiny, seed=1)
    portal.budget = Budget(iterations=20)
    action, info = portal.act()
    branch = info["principal_variation"]
    names = [a.name for a in tiny.task.actions]
    assert branch[0] == names[action] and 1 < len(branch) <= 8 and set(branch) <= set(names)
    # Without it the same action is chosen and the random stream is where it was: it draws nothing.
    monkeypatch.setattr(portal_module, "principal_variation", lambda *args, **kwargs: ())
    without = _portal(tiny, seed=1)
    without.budget = Budget(iterations=20)
    other, other_info = without.act()
    assert other == action and other_info["principal_variation"] == ()
    assert without.rng.bit_generator.state == portal.rng.bit_generator.state


def test_approx_zero_leaves_new_leaves_at_zero(tiny):
    portal = _portal(tiny, approx="zero")
    s1, root = _two_worlds_root(portal, tiny)
    portal.traverse(s1, root)
    ha1 = root.children[tiny.task.action_index["(move s t1)"]].children[0].children[
        tiny.task.action_index["(sense t1)"]]
    # -1 + 1/2 (-1) + 1/2 * 0
    assert ha1.value == pytest.approx(-1.5)
    assert ha1.children[0].value == 0.0


def test_same_seed_and_iterations_give_the_same_actions():
    problem = scenarios.load("office", 2, "high", 3)
    first = run_episode(problem, "portal", Budget(iterations=15), seed=3)
    second = run_episode(problem, "portal", Budget(iterations=15), seed=3)
    assert first.reached_goal
    assert first.actions == second.actions
    assert [t.info["tree_nodes"] for t in first.trace] == [t.info["tree_nodes"] for t in second.trace]


def _expected_steps(problem, algo, budget, seed=1):
    steps = {}
    for world, p, _state in problem.iter_worlds():
        result = run_episode(problem, algo, budget, seed=seed, world=world)
        assert result.reached_goal
        steps[world] = result.steps
    return steps, sum(problem.world_probability(w) * n for w, n in steps.items())


def test_teaser_portal_checks_the_kitchen_table_first_and_beats_ffreplan():
    problem = scenarios.load("teaser")
    # FF-Replan plans for the likelier desk: 25 steps there (12 moves, sense, grab, 10 back,
    # put); if the cup is on the kitchen table it comes back: 28. Expected 0.8*25 + 0.2*28.
    ff_steps, ff_expected = _expected_steps(problem, "ffreplan", Budget(iterations=1))
    assert ff_steps == {0: 28, 1: 25}
    assert ff_expected == pytest.approx(25.6)
    # POrTAL looks at the kitchen table on its way: 7 steps if the cup is there, else 28.
    portal_steps, portal_expected = _expected_steps(problem, "portal", Budget(iterations=100))
    assert portal_steps == {0: 7, 1: 28}
    assert portal_expected == pytest.approx(23.8)
    assert portal_expected < ff_expected


@pytest.mark.parametrize("name", ["office", "elevator"])
@pytest.mark.parametrize("algo,budget", [("ffreplan", Budget(iterations=1)), ("portal", Budget(iterations=10))])
def test_reaches_the_goal_in_every_world_with_two_locations(name, algo, budget):
    problem = scenarios.load(name, 2, "low", 0)
    for world, _p, _s in problem.iter_worlds():
        result = run_episode(problem, algo, budget, seed=world, world=world)
        assert result.reached_goal, (name, algo, world, result.actions)


def test_command_line_settings_are_typed_and_checked_by_the_solvers_settings():
    from portal_service.solvers.registry import parse_settings, settings_texts

    got = parse_settings("portal", ["choose=value", "c=5", "particles=10", "approx=siblings"])
    assert got == {"choose": "value", "c": 5.0, "particles": 10, "approx": "siblings"}
    assert isinstance(got["c"], float) and isinstance(got["particles"], int)
    assert parse_settings("pomcp", ["shaping=FALSE"]) == {"shaping": False}
    assert parse_settings("portal", settings_texts(got)) == got
    assert parse_settings("pomcp", settings_texts({"shaping": False})) == {"shaping": False}
    for algo, texts, words in [("portal", ["choose=first"], ["choose must be"]),
                               ("portal", ["nope=1"], ["no setting 'nope'", "choose"]),
                               ("portal", ["particles=1.5"], ["not an int"]),
                               ("pomcp", ["shaping=yes"], ["not a bool"]),
                               ("portal", ["c"], ["NAME=VALUE"]),
                               ("ffreplan", ["c=1"], ["its settings: none"])]:
        with pytest.raises(ValueError) as err:
            parse_settings(algo, texts)
        assert all(w in str(err.value) for w in words), str(err.value)


# The tiny problem plus a pen at s or t2 (50/50, independent of the cup): no plan for the goal
# (holding cup) senses s, yet sense s splits the worlds by where the pen is.
PEN_PROBLEM = TINY_PROBLEM.replace("cup - item", "cup pen - item")
PEN_UNCERTAINTY = TINY_UNCERTAINTY + """
[[entity]]
name = "pen"
candidates = [{ facts = ["(at pen s)"], p = 0.5 }, { facts = ["(at pen t2)"], p = 0.5 }]
"""


@pytest.fixture(scope="module")
def pen(tmp_path_factory):
    folder = write_problem(tmp_path_factory.mktemp("pen"), TINY_DOMAIN, PEN_PROBLEM, PEN_UNCERTAINTY)
    return Problem(ProblemFiles.folder(folder))


def _grow_root(problem: Problem, iterations: int, **settings) -> ObservationNode:
    portal = _portal(problem, seed=4, particles=200, **settings)
    for _ in range(iterations):
        portal.traverse(portal.root.belief.sample(portal.rng), portal.root)
    return portal.root


def test_inform_splits_offers_a_sense_that_no_plan_holds(pen):
    sense_s = pen.task.action_index["(sense s)"]
    plans = _grow_root(pen, 30)
    assert plans.belief.distinct() == 4  # cup x pen
    assert sense_s not in plans.children  # Algorithm 1: only the plans' first actions
    assert plans.splits is None

    splits = _grow_root(pen, 30, inform="splits")
    # Of the actions applicable at s (two moves, sense s) only the sense splits the particles.
    assert splits.splits == (sense_s,)
    ha = splits.children[sense_s]
    assert set(plans.children) < set(splits.children)
    # Pen at s or not: two children, each holding about half the particles, each meaningful (no
    # plan runs through them), each valued by a plan from it (approx="plan"): its value is
    # -1 (the sense) - 3 (move, sense, grab), the same in both, since the pen does not matter.
    assert len(ha.children) == 2 and sum(c.belief.total for c in ha.children.values()) == 200
    assert all(c.meaningful for c in ha.children.values())
    assert ha.n > 0 and ha.value < -3.0


def test_inform_root_offers_the_splits_at_the_root_only(pen):
    root = _grow_root(pen, 30, inform="root")
    assert root.splits == (pen.task.action_index["(sense s)"],)
    below, stack = [], [c for ha in root.children.values() for c in ha.children.values()]
    while stack:
        node = stack.pop()
        below.append(node)
        stack.extend(c for ha in node.children.values() for c in ha.children.values())
    assert below and all(node.splits is None for node in below)


def test_inform_plans_is_the_default_and_splits_changes_the_tree():
    problem = scenarios.load("elevator", 2, "medium", 3)
    default = run_episode(problem, "portal", Budget(iterations=10), seed=2)
    plans = run_episode(problem, "portal", Budget(iterations=10), seed=2, settings={"inform": "plans"})
    splits = run_episode(problem, "portal", Budget(iterations=10), seed=2, settings={"inform": "splits"})
    assert default.reached_goal and splits.reached_goal
    assert default.actions == plans.actions
    assert [t.info["tree_nodes"] for t in default.trace] == [t.info["tree_nodes"] for t in plans.trace]
    # Not a no-op: the senses it offers grow the tree at some step.
    assert [t.info["tree_nodes"] for t in splits.trace] != [t.info["tree_nodes"] for t in default.trace]
    with pytest.raises(ValueError, match="inform"):
        PortalSettings(inform="all")


def test_a_proportional_root_holds_the_prior_whatever_the_seed(tiny):
    # The tiny cup is at t1 or t2, each 1/2: 1,000 drawn particles split unevenly, and by seed.
    drawn = {tuple(sorted(c for _s, c in _portal(tiny, seed).root.belief.items())) for seed in range(8)}
    assert len(drawn) > 1 and all(sum(counts) == 1000 for counts in drawn)
    for seed in range(8):
        root = _portal(tiny, seed, root_belief="proportional", particles=1001).root.belief
        assert sorted(c for _s, c in root.items()) == [500, 501]
    with pytest.raises(ValueError, match="root_belief"):
        PortalSettings(root_belief="exact")
