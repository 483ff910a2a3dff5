"""The declared limits and admission: settings, budgets and steps bounded; a problem parsed and
grounded in a child process with a time and a memory limit, then refused over its grounded
size or memory estimate; ``portal check`` applying the same, and never a traceback."""

from __future__ import annotations

import dataclasses
import subprocess
import sys
import threading
import time
import tracemalloc
from pathlib import Path

import pytest

from portal_service import scenarios
from portal_service.admission import (LoadCancelled, ProblemLoader, ProblemSizes, check_request, check_sizes,
                                      memory_estimate, sizes_of)
from portal_service.errors import LimitError, ProblemError
from portal_service.evaluation.grid import GRID_NAMES, make_grid
from portal_service.limits import DEFAULT_LIMITS, MAX_NESTING, SETTING_LIMITS, Limits
from portal_service.model.belief import WorldBelief
from portal_service.model.observation import ObservationModel
from portal_service.scenarios.reference import ProblemRef
from portal_service.model.problem import Problem, load_problem
from portal_service.model.simulator import Simulator
from portal_service.solvers.base import Budget
from portal_service.solvers.registry import SOLVERS, settings_from_json, settings_record, solver_classes
from portal_service.testing.large_problems import hop_problem, items_problem

from conftest import write_problem

TEASER = Path(scenarios.__file__).parent / "teaser"


def nested_teaser(folder: Path, depth: int) -> Path:
    """The teaser with ``depth`` nested ``(and ...`` in move's precondition."""
    domain = (TEASER / "domain.pddl").read_text()
    deep = "(and " * depth + "(robot-at ?from)" + ")" * depth
    old = ":precondition (and (robot-at ?from) (connected ?from ?to))"
    assert old in domain
    return write_problem(folder, domain.replace(old, f":precondition (and {deep} (connected ?from ?to))"),
                         (TEASER / "problem.pddl").read_text(), (TEASER / "uncertainty.toml").read_text())


def inline(folder: Path, init: tuple = ()) -> ProblemRef:
    """A folder's three texts inline, as a client sends them."""
    return ProblemRef.inline((folder / "domain.pddl").read_text(), (folder / "problem.pddl").read_text(),
                             (folder / "uncertainty.toml").read_text(), init=init)


# ---- settings, budgets, steps -------------------------------------------------------------

def _numeric_fields(settings_class) -> list[str]:
    return [f.name for f in dataclasses.fields(settings_class)
            if type(f.default) in (int, float) and not isinstance(f.default, bool)]


@pytest.mark.parametrize("algo", list(SOLVERS))
def test_every_numeric_setting_has_a_declared_limit_and_the_defaults_pass(algo):
    _solver, settings_class = solver_classes(algo)
    declared = SETTING_LIMITS[algo]
    assert set(_numeric_fields(settings_class)) <= set(declared), "a numeric setting without a limit"
    for name in declared:  # a field, or a property derived from the fields
        assert name in {f.name for f in dataclasses.fields(settings_class)} or \
            isinstance(getattr(settings_class, name, None), property), name
    defaults = settings_record(algo)
    for name in declared:
        assert abs(getattr(defaults, name)) <= declared[name], name
    check_request(algo, defaults, None, 300)


def test_the_issues_particles_are_refused_naming_the_limit():
    settings = settings_from_json("portal", '{"particles": 1000000000}')
    with pytest.raises(LimitError) as caught:
        check_request("portal", settings, Budget(iterations=10), 300)
    assert caught.value.limit == "particles"
    assert str(caught.value) == "particles 1000000000 is over the limit 100000"


@pytest.mark.parametrize("algo, fields, limit", [
    ("portal", {"approx_particle": "sample", "approx_samples": 101}, "approx_samples"),
    ("portal", {"alpha": 11.0}, "alpha"),
    ("portal", {"dead_end_value": -1e12}, "dead_end_value"),
    ("portal", {"k": float("nan")}, "k"),
    ("portal", {"particles": 1.5}, "particles"),
    ("pomcp", {"calibration": 10_001}, "calibration"),
    ("pomcp", {"gamma": 0.999999, "epsilon": 1e-9}, "horizon"),
    ("pomcp", {"min_particles": 10**6}, "min_particles"),
    ("hindsight", {"samples": 1001}, "samples"),
    ("optimal", {"time_limit": 3600.0}, "time_limit"),
    ("optimal", {"max_nodes": 10**8}, "max_nodes"),
])
def test_a_setting_over_its_limit_is_refused_naming_it(algo, fields, limit):
    settings = settings_record(algo, fields)  # the record's own checks let these through
    with pytest.raises(LimitError) as caught:
        check_request(algo, settings, None, 300)
    assert caught.value.limit == limit
    assert str(caught.value).startswith(limit + " ")


@pytest.mark.parametrize("budget, max_steps, limit", [
    (Budget(iterations=10**9), 300, "iterations"),
    (Budget(seconds=601.0), 300, "seconds"),
    (Budget(iterations=10, first_action_factor=50.0), 300, "first_action_factor"),
    (Budget(iterations=10), 10**6, "max_steps"),
    (Budget(iterations=10), 0, "max_steps"),
])
def test_budgets_and_steps_over_their_limits_are_refused(budget, max_steps, limit):
    with pytest.raises(LimitError) as caught:
        check_request("portal", settings_record("portal"), budget, max_steps)
    assert caught.value.limit == limit


@pytest.mark.parametrize("grid_name", GRID_NAMES)
def test_every_cell_of_the_bench_grids_is_within_the_limits(grid_name):
    grid = make_grid(grid_name, 1.0 if grid_name == "paper" else None)  # the paper's own budgets
    assert grid.cells
    for cell in grid.cells:
        settings = settings_record(cell.algo, cell.solver_settings)
        check_request(cell.algo, settings, cell.budget(), cell.max_steps)


def test_the_limits_agree_with_the_wire():
    from portal_service.transport.fields import MAX_INIT_LITERALS, MAX_SOURCE_TEXT

    assert DEFAULT_LIMITS.file_bytes == MAX_SOURCE_TEXT
    assert DEFAULT_LIMITS.init_literals == MAX_INIT_LITERALS


# ---- grounded size and memory -------------------------------------------------------------

@pytest.mark.parametrize("name", scenarios.BUILTINS)
def test_every_builtin_at_its_largest_is_far_inside_the_limits(name, load_scenario):
    problem = load_scenario(name, scenarios.MAX_LOCATIONS)
    sizes = sizes_of(problem)
    check_sizes(sizes, particles=SETTING_LIMITS["portal"]["particles"])
    assert sizes.ground_actions * 10 < DEFAULT_LIMITS.ground_actions


@pytest.mark.parametrize("field, sizes", [
    ("ground_actions", ProblemSizes(50_001, 10, 2)),
    ("fluent_atoms", ProblemSizes(10, 20_001, 2)),
    ("worlds", ProblemSizes(10, 10, 1_000_001)),
    ("memory_mb", ProblemSizes(45_000, 20_000, 200_000)),
])
def test_a_problem_over_a_size_limit_is_refused_naming_it(field, sizes):
    with pytest.raises(LimitError) as caught:
        check_sizes(sizes, path="my-folder")
    assert caught.value.limit == field
    assert str(caught.value).startswith("my-folder: ")


def test_particles_count_in_the_memory_estimate():
    sizes = ProblemSizes(400, 150, 1000)
    check_sizes(sizes, particles=1000)
    with pytest.raises(LimitError) as caught:
        check_sizes(sizes, Limits(memory_mb=16.0), particles=100_000)
    assert caught.value.limit == "memory_mb" and "100000 particles" in str(caught.value)


def _traced_peak(build) -> tuple[Problem, int]:
    tracemalloc.start()
    try:
        problem = build()
        WorldBelief(problem, ObservationModel(Simulator(problem)))
        return problem, tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


@pytest.mark.parametrize("make", ["teaser", "office", "hop8", "items4x10"])
def test_the_memory_estimate_is_above_the_traced_peak(make, tmp_path):
    scenarios.load("teaser")  # the model's modules imported before the tracing starts (not what was loaded)
    if make == "hop8":
        folder = hop_problem(tmp_path / make, 8)
    elif make == "items4x10":
        folder = items_problem(tmp_path / make, 4, 10)
    else:
        folder = None
    problem, peak = _traced_peak(lambda: scenarios.load(make) if folder is None else load_problem(folder))
    assert memory_estimate(sizes_of(problem)) > peak


# ---- parse depth --------------------------------------------------------------------------

def test_two_thousand_nested_brackets_are_a_problem_error_not_a_recursion_error(tmp_path):
    folder = nested_teaser(tmp_path / "nested", 2000)
    with pytest.raises(ProblemError) as caught:
        load_problem(folder)
    assert caught.value.path.endswith("domain.pddl")
    assert f"nested deeper than the limit of {MAX_NESTING}" in caught.value.message


def test_nesting_at_the_limit_still_loads(tmp_path):
    # move's precondition is at depth 5 in the domain; the limit leaves room for that
    load_problem(nested_teaser(tmp_path / "deep", MAX_NESTING - 10))


# ---- loading in a child process -----------------------------------------------------------

def test_an_inline_problem_loads_with_the_sizes_the_child_found():
    source = inline(TEASER, init=("robot-at hall", "not robot-at start"))
    problem, sizes = ProblemLoader().load(source)
    assert sizes.ground_actions == len(problem.task.actions) == 68
    assert (sizes.fluent_atoms, sizes.worlds) == (problem.task.n_atoms, problem.n_worlds)
    assert 0 < sizes.seconds < DEFAULT_LIMITS.load_seconds


def test_a_folder_is_loaded_and_a_missing_one_named(tmp_path):
    problem, sizes = ProblemLoader().load(ProblemRef.folder(TEASER))
    assert sizes == dataclasses.replace(sizes_of(problem), seconds=sizes.seconds)
    with pytest.raises(ProblemError) as caught:
        ProblemLoader().load(ProblemRef.folder(tmp_path / "absent"))
    assert "absent" in str(caught.value)


def test_an_invalid_problem_comes_back_as_its_problem_error():
    teaser = inline(TEASER)
    source = dataclasses.replace(teaser, texts=(teaser.texts[0].replace(":precondition", ":precond", 1),
                                                *teaser.texts[1:]))
    with pytest.raises(ProblemError) as caught:
        ProblemLoader().load(source)
    assert caught.value.path.endswith("domain.pddl") and "invalid PDDL" in caught.value.message


def test_nested_brackets_inline_are_refused_by_the_child(tmp_path):
    with pytest.raises(ProblemError) as caught:
        ProblemLoader().load(inline(nested_teaser(tmp_path / "nested", 2000)))
    assert "nested deeper than the limit" in str(caught.value)


def test_a_text_over_its_size_is_refused_before_any_process_starts():
    teaser = inline(TEASER)
    source = dataclasses.replace(teaser, texts=(teaser.texts[0], teaser.texts[1] + ";" + "x" * DEFAULT_LIMITS.file_bytes,
                                                teaser.texts[2]))
    started = time.perf_counter()
    with pytest.raises(LimitError) as caught:
        ProblemLoader().load(source)
    assert caught.value.limit == "file_bytes" and caught.value.path == "problem.pddl"
    assert time.perf_counter() - started < 0.1


def test_thirty_cells_of_a_four_parameter_action_are_refused_within_the_time_limit(tmp_path):
    limits = Limits(load_seconds=3.0)
    source = inline(hop_problem(tmp_path / "hop30", 30))
    started = time.perf_counter()
    with pytest.raises(LimitError) as caught:
        ProblemLoader(limits).load(source)
    took = time.perf_counter() - started
    assert caught.value.limit == "load_seconds", caught.value
    assert "3 s" in str(caught.value)
    assert limits.load_seconds <= took < limits.load_seconds + 1.5


def test_a_problem_needing_more_memory_than_the_child_may_have_is_refused(tmp_path):
    limits = Limits(load_seconds=60.0, load_memory_mb=250.0)
    with pytest.raises(LimitError) as caught:
        ProblemLoader(limits).load(inline(hop_problem(tmp_path / "hop20", 20)))
    assert caught.value.limit == "load_memory_mb", caught.value
    assert "250 MiB" in str(caught.value)


def test_a_problem_over_the_ground_action_limit_is_refused_after_grounding(tmp_path):
    limits = Limits(ground_actions=5_000)
    with pytest.raises(LimitError) as caught:
        ProblemLoader(limits).load(inline(hop_problem(tmp_path / "hop10", 10)))
    assert caught.value.limit == "ground_actions"
    assert "ground actions 10002 is over the limit 5000" in str(caught.value)


def test_a_cancel_ends_a_load_at_once(tmp_path):
    loader = ProblemLoader(Limits(load_seconds=60.0, concurrent_loads=1))
    source = inline(hop_problem(tmp_path / "hop30", 30))
    cancel = threading.Event()
    outcome: list = []

    def load(event):
        try:
            loader.load(source, cancel=event)
        except Exception as exc:  # noqa: BLE001 - the test looks at which
            outcome.append((exc, time.perf_counter()))

    first = threading.Thread(target=load, args=(cancel,))
    first.start()
    second_cancel = threading.Event()
    second = threading.Thread(target=load, args=(second_cancel,))  # waits for the one slot
    second.start()
    deadline = time.perf_counter() + 10
    while loader.running() < 1 and time.perf_counter() < deadline:  # the first one's child has started
        time.sleep(0.01)
    assert loader.running() == 1 and not outcome  # the second waits for the slot
    cancelled_at = time.perf_counter()
    cancel.set()
    second_cancel.set()
    first.join(5)
    second.join(5)
    assert len(outcome) == 2
    assert all(isinstance(exc, LoadCancelled) for exc, _ in outcome)
    assert max(at for _, at in outcome) - cancelled_at < 1.0


# ---- portal check -------------------------------------------------------------------------

def test_check_says_it_applies_the_limits(portal_cli):
    proc = portal_cli("check", "teaser")
    assert proc.returncode == 0, proc.stderr
    line = next(line for line in proc.stdout.splitlines() if line.startswith("within limits: "))
    assert f"ground actions 68 of {DEFAULT_LIMITS.ground_actions}" in line and "portal serve" in line


def test_check_refuses_twenty_cells_of_a_four_parameter_action_in_one_line(portal_cli, tmp_path):
    folder = hop_problem(tmp_path / "hop20", 20)
    started = time.perf_counter()
    proc = portal_cli("check", str(folder))
    assert time.perf_counter() - started < DEFAULT_LIMITS.load_seconds + 5
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr and len(proc.stderr.splitlines()) == 1, proc.stderr
    assert str(folder) in proc.stderr and ("over the limit" in proc.stderr or "than the limit" in proc.stderr)


def test_check_worlds_into_a_closed_pipe_ends_quietly(tmp_path):
    """``portal check DIR --worlds | head -1``: the reader closes after one line."""
    folder = items_problem(tmp_path / "items", 5, 10)  # 100000 worlds, far more than a pipe holds
    proc = subprocess.Popen([sys.executable, "-m", "portal_service.cli", "check", str(folder), "--worlds",
                             "--max-worlds", "1"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    first = proc.stdout.readline()
    proc.stdout.close()
    stderr = proc.stderr.read()
    code = proc.wait(timeout=120)
    assert first.startswith("problem ")
    assert "Traceback" not in stderr and "BrokenPipe" not in stderr, stderr
    assert stderr == ""
    assert code == 141


def test_run_into_a_closed_pipe_ends_quietly():
    """``portal run ... | true``: the reader is gone before the first step is printed."""
    proc = subprocess.Popen([sys.executable, "-m", "portal_service.cli", "run", "teaser", "--algo", "ffreplan",
                             "--world", "1"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    proc.stdout.close()  # long before the child has imported what it needs to print anything
    stderr = proc.stderr.read()
    code = proc.wait(timeout=120)
    assert "Traceback" not in stderr and stderr == "", stderr
    assert code == 141
