"""Fast Downward, for real: plans reach the goal, the fast path agrees with the full driver,
plans are cached by state, and "no plan" and "out of time" are results, not exceptions."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from portal_service import scenarios
from portal_service.model.problem import load_problem
from portal_service.model.simulator import FAILED, Simulator
from portal_service.planning.determinize import FastPathUnavailable
from portal_service.planning.fast_downward import CONFIGS, FastDownward, PlanStatus, planner_available

pytestmark = pytest.mark.skipif(not planner_available(), reason="Fast Downward is not installed")

SEEDS = (0, 1, 2)
TEASER = Path(scenarios.HERE) / "teaser"


@pytest.fixture(scope="module")
def planner(load_scenario):
    """(scenario, seed, config) -> FastDownward, one per module (the SAS+ template is built once)."""
    cache: dict[tuple, FastDownward] = {}

    def get(name: str, seed: int, config: str) -> FastDownward:
        key = (name, seed, config)
        if key not in cache:
            cache[key] = FastDownward(load_scenario(name, 4, "low", seed), config)
        return cache[key]

    return get


def simulate(sim: Simulator, state: int, plan) -> int:
    """Execute a plan step by step; every step must succeed. Returns the final state."""
    for action in plan:
        step = sim.step(state, action)
        assert step.observation != FAILED, f"{sim.actions[action].name} is not applicable"
        state = step.state
    return state


def wander(sim: Simulator, state: int, rng: np.random.Generator, steps: int) -> int:
    """A few random applicable actions: a determinized state in the middle of an episode."""
    for _ in range(steps):
        applicable = sim.applicable_actions(state)
        state = sim.step(state, applicable[int(rng.integers(len(applicable)))]).state
    return state


# ---- (a) a plan for a sampled world reaches the goal in that world --------------------------

@pytest.mark.parametrize("config", sorted(CONFIGS))
@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("name", scenarios.BUILTINS)
def test_plan_for_a_sampled_world_reaches_the_goal_in_it(planner, name, seed, config):
    fd = planner(name, seed, config)
    problem = fd.problem
    world = problem.sample_world(np.random.default_rng([seed, 1]))
    state = problem.initial_state(world)
    result = fd.plan(state)
    assert result.status is PlanStatus.PLAN, result.detail
    assert result.path == "fast"  # the translate-once template served it, no fallback
    sim = Simulator(problem)
    assert result.plan and result.cost == sim.plan_cost(result.plan)  # ward's doors cost 3, so not the length
    assert not sim.is_goal(state)
    assert sim.is_goal(simulate(sim, state, result.plan))


def test_optimal_teaser_plans_have_the_lengths_worked_out_by_hand(planner):
    """Cup on ktable: start-hall-kitchen-ktable, sense, grab, back to kitchen, put = 7 steps.
    Cup on the desk: start-hall-kitchen-corridor1..8-office-desk is 12 moves, sense, grab,
    desk-office-corridor8..1-kitchen is 10 moves, put = 25 steps.
    """
    fd = planner("teaser", 0, "optimal")
    problem = fd.problem
    assert [fd.plan(problem.initial_state(w)).cost for w in range(problem.n_worlds)] == [7, 12 + 2 + 10 + 1]
    assert fd.action_names(fd.plan(problem.initial_state(0)).plan) == [
        "(move start hall)", "(move hall kitchen)", "(move kitchen ktable)", "(sense ktable)",
        "(grab cup ktable)", "(move ktable kitchen)", "(put cup kitchen)"]


# ---- (b) the fast path (search only) agrees with the full driver ----------------------------

def determinized_states(problem, sim, seed: int) -> list[int]:
    rng = np.random.default_rng([seed, 7])
    out = []
    for steps in (0, 6, 15):
        state = wander(sim, problem.initial_state(problem.sample_world(rng)), rng, steps)
        if not sim.is_goal(state):
            out.append(state)
    return out


@pytest.mark.parametrize("config", sorted(CONFIGS))
@pytest.mark.parametrize("seed", (0, 1))
@pytest.mark.parametrize("name", scenarios.BUILTINS)
def test_fast_path_agrees_with_the_driver(planner, name, seed, config):
    fd = planner(name, seed, config)
    problem, sim = fd.problem, fd.sim
    for state in determinized_states(problem, sim, seed):
        try:
            fast = fd.plan_fast(state)
        except FastPathUnavailable as exc:
            pytest.fail(f"the SAS+ template cannot express a reachable state: {exc}")
        driver = fd.plan_driver(state)
        assert (fast.path, driver.path) == ("fast", "driver")
        assert fast.status is driver.status, (fast.detail, driver.detail)
        if fast.status is not PlanStatus.PLAN:
            continue
        for result in (fast, driver):
            assert sim.is_goal(simulate(sim, state, result.plan))
        if config == "optimal":
            assert fast.cost == driver.cost


# ---- (c) plans are cached by state ----------------------------------------------------------

def test_plans_are_cached_by_state(load_scenario):
    fd = FastDownward(load_scenario("office", 4, "low", 0))
    problem = fd.problem
    first_state, second_state = problem.initial_state(0), problem.initial_state(1)
    first = fd.plan(first_state)
    assert first.status is PlanStatus.PLAN and not first.cached and first.path == "fast"
    again = fd.plan(first_state)
    assert again.cached and again.path == "cache" and again.search_time == 0.0
    assert (again.status, again.plan) == (first.status, first.plan)
    assert (fd.stats["calls"], fd.stats["cache_hits"], fd.stats["fast"]) == (2, 1, 1)
    other = fd.plan(second_state)  # a different state is not a hit
    assert not other.cached and fd.stats["fast"] == 2


# ---- (d) "no plan exists" is a result --------------------------------------------------------

def teaser_with_a_bin(folder: Path) -> Path:
    """The teaser plus a bin in the hall. A cup put in the bin is in no cell and cannot be taken
    out again (no action removes ``in``), so the goal (at cup kitchen) becomes unreachable."""
    folder.mkdir()
    for name in ("domain.pddl", "uncertainty.toml"):
        (folder / name).write_text((TEASER / name).read_text())
    text = (TEASER / "problem.pddl").read_text()
    assert "    cup - item)" in text and "    (hand-empty)\n" in text
    text = text.replace("    cup - item)", "    cup - item\n    bin - container)")
    text = text.replace("    (hand-empty)\n", "    (hand-empty)\n    (at bin hall)\n")
    (folder / "problem.pddl").write_text(text)
    return folder


def test_a_state_with_no_plan_gives_unsolvable(tmp_path):
    problem = load_problem(teaser_with_a_bin(tmp_path / "bin"))
    sim = Simulator(problem)
    index = problem.task.action_index
    state = problem.initial_state(0)  # the cup is on ktable
    for name in ("(move start hall)", "(move hall kitchen)", "(move kitchen ktable)", "(sense ktable)",
                 "(grab cup ktable)", "(move ktable kitchen)", "(move kitchen hall)", "(sense hall)",
                 "(put-in cup bin hall)"):
        state = simulate(sim, state, [index[name]])
    assert "(in cup bin)" in problem.task.atoms_of(state)

    fd = FastDownward(problem, "optimal")
    assert fd.plan(problem.initial_state(0)).status is PlanStatus.PLAN  # solvable before
    result = fd.plan(state)
    assert result.status is PlanStatus.UNSOLVABLE, result.detail
    assert result.plan == ()
    assert fd.plan(state).cached  # "no plan" is a result worth remembering
    assert fd.plan_driver(state).status is PlanStatus.UNSOLVABLE
    assert FastDownward(problem, "satisficing").plan(state).status is PlanStatus.UNSOLVABLE


# ---- (e) a per-job time limit ----------------------------------------------------------------

def test_the_exit_codes_are_named_as_the_installed_driver_names_them():
    """Every name of planning/exit_codes.py is the number Fast Downward's own driver/returncodes.py
    gives it, and every code that file names is there; a code outside the contract is an error."""
    import importlib.util

    from portal_service.planning.downward_install import DOWNWARD_ROOT
    from portal_service.planning.exit_codes import ExitCode, status_of

    spec = importlib.util.spec_from_file_location("fd_returncodes", DOWNWARD_ROOT / "driver" / "returncodes.py")
    returncodes = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(returncodes)
    theirs = {name: value for name, value in vars(returncodes).items() if name.isupper() and isinstance(value, int)}
    assert {code.name: code.value for code in ExitCode} == theirs
    assert status_of(ExitCode.SUCCESS) is PlanStatus.PLAN
    assert status_of(ExitCode.SEARCH_UNSOLVABLE) is PlanStatus.UNSOLVABLE
    assert status_of(ExitCode.SEARCH_OUT_OF_TIME) is PlanStatus.TIMEOUT
    assert status_of(ExitCode.SEARCH_OUT_OF_MEMORY) is PlanStatus.ERROR
    assert status_of(-9) is PlanStatus.ERROR  # killed by a signal


@pytest.mark.parametrize("fast_path", [True, False], ids=["fast", "driver"])
def test_a_tiny_time_limit_gives_timeout(load_scenario, fast_path):
    problem = load_scenario("elevator", 4, "low", 0)
    state = problem.initial_state(0)
    fd = FastDownward(problem, "optimal", time_limit=0.001, fast_path=fast_path)
    fd.template  # translate outside the timed job: the limit is per planner call
    result = fd.plan(state)
    assert result.status is PlanStatus.TIMEOUT, result
    assert result.plan == ()
    assert result.search_time < 1.0  # the job was stopped, not waited for
    assert not fd.plan(state).cached  # a timeout is not a fact about the state
    assert FastDownward(problem, "optimal", fast_path=fast_path).plan(state).status is PlanStatus.PLAN


def test_a_plan_answers_every_state_on_its_way(load_scenario):
    """The cache stores each plan's suffixes: no second planner call along a plan."""
    problem = load_scenario("office", 2, "low", 0)
    planner = FastDownward(problem)
    sim = Simulator(problem)
    state = problem.initial_state(1)
    first = planner.plan(state)
    assert first.status is PlanStatus.PLAN and len(first.plan) > 3
    runs = planner.stats["fast"] + planner.stats["driver"]
    for k, action in enumerate(first.plan[:-1]):
        state = sim.step(state, action).state
        again = planner.plan(state)
        assert again.cached and again.plan == first.plan[k + 1:]
    assert planner.stats["fast"] + planner.stats["driver"] == runs


@pytest.mark.parametrize("name", scenarios.BUILTINS)
def test_the_search_is_chosen_by_what_the_task_holds(load_scenario, name):
    """LM-cut takes neither conditional effects nor axioms; a STRIPS task keeps it for optimal
    plans and A* with FF for satisficing ones (tests/test_pddl_features.py: the other cases)."""
    problem = load_scenario(name)
    plain = all(a.plain for a in problem.task.actions) and not problem.task.axiom_strata
    optimal, satisficing = FastDownward(problem, "optimal"), FastDownward(problem, "satisficing")
    try:
        if plain:
            assert optimal.search_args == ("--search", "astar(lmcut())")
        else:
            assert "lmcut" not in optimal.chosen_config
        assert satisficing.search_args[-1].startswith("astar(ff(")
        assert optimal.features in optimal.chosen_config
    finally:
        optimal.close()
        satisficing.close()
