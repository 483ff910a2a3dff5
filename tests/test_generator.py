"""The paper's uncertainty generator, world sampling and world numbering.

Paper: N candidate locations per entity, listed from least to most likely; with ``low`` variance
each is half as likely as the next (1/15, 2/15, 4/15, 8/15 for N = 4), ``medium`` 75% as likely,
``high`` uniform.
"""

from __future__ import annotations

import itertools
import math
import tomllib
from fractions import Fraction

import numpy as np
import pytest

from portal_service import scenarios
from portal_service.scenarios import location_probabilities

RATIO = {"low": Fraction(1, 2), "medium": Fraction(3, 4), "high": Fraction(1)}
GENERATED = ("office", "elevator")  # the teaser's uncertainty file is fixed


def paper_probabilities(n: int, variance: str) -> list[Fraction]:
    """p_i proportional to ratio^(n-1-i), i = 0..n-1, exactly."""
    weights = [RATIO[variance] ** (n - 1 - i) for i in range(n)]
    return [w / sum(weights) for w in weights]


def test_paper_examples_by_hand():
    assert location_probabilities(4, "low") == pytest.approx([1 / 15, 2 / 15, 4 / 15, 8 / 15], abs=1e-15)
    assert location_probabilities(2, "low") == pytest.approx([1 / 3, 2 / 3], abs=1e-15)
    # medium, N = 2: 0.75 : 1 -> 3/7, 4/7
    assert location_probabilities(2, "medium") == pytest.approx([3 / 7, 4 / 7], abs=1e-15)
    assert location_probabilities(5, "high") == pytest.approx([0.2] * 5, abs=1e-15)


@pytest.mark.parametrize("variance", scenarios.VARIANCES)
@pytest.mark.parametrize("n", range(scenarios.MIN_LOCATIONS, scenarios.MAX_LOCATIONS + 1))
def test_location_probabilities_match_the_paper(n, variance):
    got = location_probabilities(n, variance)
    want = paper_probabilities(n, variance)
    assert len(got) == n
    assert got == pytest.approx([float(p) for p in want], rel=1e-12, abs=0)
    assert math.fsum(got) == pytest.approx(1.0, abs=1e-12)
    for a, b in zip(got, got[1:]):  # increasing, with the variance's ratio between neighbours
        assert a / b == pytest.approx(float(RATIO[variance]), rel=1e-12)


def test_location_probabilities_refuse_an_unknown_variance():
    with pytest.raises(ValueError, match="extreme"):
        location_probabilities(4, "extreme")


def pool_of(name: str) -> dict[str, list[str]]:
    spec = tomllib.loads((scenarios.HERE / name / "scenario.toml").read_text())
    return {e["name"]: [e["template"].replace("?", cell) for cell in e["pool"]] for e in spec["entity"]}


@pytest.mark.parametrize("name", GENERATED)
@pytest.mark.parametrize("n, variance", [(2, "low"), (4, "medium"), (10, "high"), (7, "low")])
@pytest.mark.parametrize("seed", [0, 1, 7])
def test_generated_files_load_with_n_candidates_at_the_paper_probabilities(load_scenario, name, n, variance, seed):
    problem = load_scenario(name, n, variance, seed)
    pools = pool_of(name)
    assert [e.name for e in problem.uncertainty.entities] == list(pools)
    want = location_probabilities(n, variance)
    for entity in problem.uncertainty.entities:
        assert len(entity.candidates) == n
        assert [c.p for c in entity.candidates] == pytest.approx(want, rel=1e-12)
        facts = [c.facts for c in entity.candidates]
        assert all(len(f) == 1 for f in facts)
        assert len(set(facts)) == n  # n distinct locations
        assert {f[0] for f in facts} <= set(pools[entity.name])
    assert problem.n_worlds == n ** len(pools)


@pytest.mark.parametrize("name", GENERATED)
def test_generation_is_deterministic_in_the_seed(name):
    texts = {seed: scenarios.generate_uncertainty(name, 4, "low", seed) for seed in range(6)}
    for seed, text in texts.items():
        assert scenarios.generate_uncertainty(name, 4, "low", seed) == text
    assert len(set(texts.values())) > 1  # and the seed matters


def test_the_teaser_is_fixed(load_scenario):
    problem = load_scenario("teaser")
    assert [(c.facts, c.p) for c in problem.uncertainty.entities[0].candidates] == [
        (("(at cup ktable)",), 0.2), (("(at cup desk)",), 0.8)]


@pytest.mark.parametrize("name, n, variance", [("teaser", 4, "low"), ("office", 3, "low"), ("elevator", 2, "medium")])
def test_sample_world_draws_worlds_with_their_probabilities(load_scenario, name, n, variance):
    problem = load_scenario(name, n, variance, 3)
    draws = 20_000
    rng = np.random.default_rng(12345)
    counts = np.bincount([problem.sample_world(rng) for _ in range(draws)], minlength=problem.n_worlds)
    assert len(counts) == problem.n_worlds
    expected = np.array([problem.world_probability(w) for w in range(problem.n_worlds)]) * draws
    assert expected.sum() == pytest.approx(draws)
    chi2 = float(((counts - expected) ** 2 / expected).sum())
    dof = problem.n_worlds - 1
    # Mean dof, standard deviation sqrt(2 dof): six deviations is a generous, seeded bound.
    assert chi2 < dof + 6 * math.sqrt(2 * dof) + 10, (chi2, dof)


def test_sample_world_is_reproducible(load_scenario):
    problem = load_scenario("office", 4, "medium", 0)
    a = [problem.sample_world(np.random.default_rng(9)) for _ in range(3)]
    b = [problem.sample_world(np.random.default_rng(9)) for _ in range(3)]
    assert a == b


@pytest.mark.parametrize("name, n", [("teaser", 4), ("office", 3), ("elevator", 4)])
def test_world_indices_round_trip(load_scenario, name, n):
    problem = load_scenario(name, n, "low", 0)
    choices = list(itertools.product(*(range(r) for r in problem.radix)))
    assert len(choices) == problem.n_worlds
    worlds = list(problem.iter_worlds())
    for index, choice in enumerate(choices):  # mixed radix, the last entity fastest
        assert problem.world_index(choice) == index
        assert problem.world_choice(index) == choice
        w, p, state = worlds[index]
        assert w == index
        assert p == pytest.approx(problem.world_probability(index), rel=1e-12)
        assert state == problem.initial_state(index)
        facts = [e.candidates[d].facts[0] for e, d in zip(problem.uncertainty.entities, choice)]
        assert problem.world_facts(index) == facts
        assert set(problem.task.atoms_of(state)) >= set(facts)
    assert math.fsum(p for _w, p, _s in worlds) == pytest.approx(1.0, abs=1e-12)
    for bad in (-1, problem.n_worlds):
        with pytest.raises(IndexError):
            problem.world_choice(bad)


def test_check_worlds_lists_the_teasers_two_worlds(portal_cli):
    proc = portal_cli("check", "teaser", "--worlds")
    assert proc.returncode == 0, proc.stderr
    assert "possible worlds 2" in proc.stdout
    rows = [line.split("\t") for line in proc.stdout.splitlines() if "\t" in line]
    assert rows == [["0", "0.2", "(at cup ktable)"], ["1", "0.8", "(at cup desk)"]]


def test_check_worlds_lists_every_world_of_a_generated_variant(portal_cli, load_scenario):
    proc = portal_cli("check", "office", "--worlds", "--locations", "2", "--variance", "medium", "--seed", "5")
    assert proc.returncode == 0, proc.stderr
    problem = load_scenario("office", 2, "medium", 5)
    rows = [line.split("\t") for line in proc.stdout.splitlines() if "\t" in line]
    assert [int(r[0]) for r in rows] == list(range(problem.n_worlds)) == list(range(8))
    for index, p, atoms in rows:
        assert float(p) == pytest.approx(problem.world_probability(int(index)), rel=1e-5)
        assert atoms == " ".join(problem.world_facts(int(index)))
