"""Hindsight optimization, FF-Hindsight style (Yoon et al. 2008): sample determinizations of the
future from the posterior, solve each one optimally, and pick the action that is best on average.

Here a determinization is a world w (the hidden entities' places); transitions are already
deterministic. At each decision, with b the exact posterior over worlds given the real history
(the episode's :class:`WorldBelief`), and s_w world w's current state,

    w_1..w_K ~ b                                        (K = ``samples``, the solver's RNG)
    Q(a) = -c(a) + (1/K) sum_k -[(1 - f(a)) d*(T(s_{w_k}, a)) + f(a) d*(s_{w_k})]   for each applicable a,
    a* = argmax_a Q(a)                                   (ties by the RNG),

where c(a) is the action's cost (1 without action costs), d*(s) the cost of a cheapest plan from
s (Fast Downward's optimal configuration), T(s, a) = s when a is not applicable in s (the
action fails: state unchanged, still -c(a)) and f(a) the probability that it slips though
applicable (the observation model's; 0 without noise). The worlds are drawn from the episode's
belief, which weighs them by every likelihood a noisy sensor gives; a determinization knows its
world and senses nothing, so a sensor's noise changes only which worlds are drawn. The
candidate actions are those applicable in the sampled states (by the knowability rule all
samples agree; the union is taken, in index order, if they do not). Hindsight values acting as
if the world would be revealed after the first step, so it never pays for information: on the
teaser it heads for the likely desk first (see ``tests/test_hindsight.py``). The same blind spot
makes it dither when the posterior is split: in the elevator with 4 uniform locations, moving up,
moving down and sensing in the shaft can all leave the mean distance unchanged; the tie goes to
the RNG, the samples change every step, and the robot random-walks.

**Tried and not kept: samples kept across decisions** (keeping each sampled world while the real
observations agree with it, ties broken toward a shortest plan of the heaviest sample). With
fixed samples the mean distance has a fixed minimum between the candidate places and the robot
oscillates there for good; fresh samples at least random-walk out of it. Nothing else can pull it out: in every
sampled world the robot already knows where things are, so a sense is never worth its step.

**Work per decision.** It is fixed: ``samples`` determinizations and at most one optimal plan per
distinct successor state. The :class:`Budget` is accepted for the common interface and not
consulted: hindsight is not anytime, its samples are a setting (a property of the estimator,
like POMCP's c), and reading the budget's iterations as samples would make the first decision's
5x startup factor change the estimator. The planner's own time limit bounds each search.

**Fewer searches, same decision.** d*(T(s, a)) >= d*(s) - c(a), with equality for the first action
of a known shortest plan from s. The actions are evaluated in decreasing order of this upper
bound on Q, one sampled world at a time; an action is abandoned as soon as its bound falls
below the best Q found so far (strictly below, so every tie is still evaluated and broken by
the RNG). The decision is exactly the one full evaluation would give. Distances are cached per
state (with every state along each plan), across decisions (what a decision costs:
docs/PERFORMANCE.md, "Search").

**Where d* comes from** (``distances``). By default Fast Downward's optimal search (the workers,
in the service). With ``"state-space"``, a backward Dijkstra over the simulator's reachable
states of the world (:class:`~portal_service.limit.statespace.StateSpaceDistances`) gives the
d* of every state of it at once; where that space does not close within its state cap (the
office domain), it falls back to the planner. d* is the same number either way, the bounds
prune only strictly and ties are broken over the same maximal actions, so the decisions are the
same to the action (``tests/test_hindsight.py``); only the time differs: on elevator, where a
world's reachable space is 7,937 states (0.6 s to enumerate and solve, N = 2 or 4), one
enumeration replaces hundreds of searches,
which is what makes hindsight in every world of a variant (``bench/expected_steps.py``)
affordable.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

from portal_service.planning.fast_downward import FastDownward
from portal_service.solvers.base import Budget, Context, argmax_random
from portal_service.limit.bounds import OptimalDistances, is_optimal
from portal_service.limit.statespace import StateSpaceDistances

@dataclass(frozen=True)
class HindsightSettings:
    samples: int = 8
    """Determinizations (worlds drawn from the exact posterior) per decision."""
    config: str = "optimal"
    """Fast Downward configuration for d* when the context brings no optimal planner."""
    distances: str = "planner"
    """Where d* comes from: "planner" (Fast Downward) or "state-space" (Dijkstra in the
    simulator's state space, the planner where that space is too large); same decisions."""

    def __post_init__(self):
        if self.samples < 1:
            raise ValueError("samples must be at least 1")
        if self.distances not in ("planner", "state-space"):
            raise ValueError("distances must be 'planner' or 'state-space'")
        if not self.config.startswith("optimal"):
            raise ValueError(f"hindsight needs shortest plans: config {self.config!r} is not an optimal one")


class Hindsight:
    """The planner: owns the RNG (the context's) and the distance cache; reads the episode's belief."""

    name = "hindsight"
    FORK_SHARES = ("dist",)  # d* depends on the state alone (see base.fork)

    def __init__(self, settings: HindsightSettings, ctx: Context, budget: Budget):
        self.settings = settings
        self.ctx = ctx
        self.budget = budget  # not consulted: see the module docstring
        self.problem = ctx.problem
        self.sim = ctx.simulator
        self.rng = ctx.rng
        self.belief = ctx.belief  # the episode's; the loop updates it
        planner = ctx.planner
        if planner is None or not is_optimal(planner):  # a satisficing planner gives no d*
            planner = FastDownward(self.problem, settings.config)
        if settings.distances == "state-space":
            self.dist = StateSpaceDistances(self.problem, self.sim, planner)
        else:
            self.dist = OptimalDistances(self.problem, planner, self.sim)

    def act(self) -> tuple[int, dict]:
        started = time.perf_counter()
        searches0, lookups0, hits0 = self.dist.planner_searches, self.dist.lookups, self.dist.hits
        belief = self.belief.sample(self.settings.samples, self.rng)
        states = list(belief.counts)  # distinct sampled states, in draw order
        weights = [belief.counts[s] for s in states]
        k = belief.total
        sim = self.sim
        actions = sim.applicable_actions(states[0])
        if any(sim.applicable_actions(s) != actions for s in states[1:]):
            merged: set[int] = set()
            for s in states:
                merged.update(sim.applicable_actions(s))
            actions = tuple(sorted(merged))
        here = [self.dist(s) for s in states]
        known = self.dist.known

        def successor(s: int, a: int) -> int:
            return sim.step(s, a).state  # a failed action leaves the state unchanged

        fails = self.ctx.model.noise.fail  # a slip leaves the state where it was, at the action's cost

        # Upper bound of Q(a) from what is known without searching: d* >= d*(s) - c(a).
        def optimistic(a: int) -> float:
            cost = sim.cost(a)
            slip = fails[a]
            total = 0.0
            for s, d0, n in zip(states, here, weights):
                d = known(successor(s, a))
                d = d if d is not None else max(0, d0 - cost)
                total += n * ((1.0 - slip) * d + slip * d0 if slip else d)
            return -cost - total / k

        order = sorted(range(len(actions)), key=lambda i: (-optimistic(actions[i]), i))
        q: dict[int, float] = {}
        best = -math.inf
        for i in order:
            a = actions[i]
            if optimistic(a) < best:
                continue
            exact = True
            for j in sorted(range(len(states)), key=lambda j: -weights[j]):  # heaviest first
                self.dist(successor(states[j], a))
                if optimistic(a) < best:
                    exact = False
                    break
            if exact:
                q[a] = optimistic(a)  # every distance is known now: the exact Q
                best = max(best, q[a])
        candidates = [a for a in actions if a in q]
        choice = candidates[argmax_random([q[a] for a in candidates], self.rng)]
        info = {
            "samples": k,
            "distinct_states": len(states),
            "q": q,
            "planner_calls": self.dist.planner_searches - searches0,
            "cache_hits": self.dist.hits - hits0,
            "distance_lookups": self.dist.lookups - lookups0,
            "seconds": time.perf_counter() - started,
        }
        return choice, info

    def update(self, action: int, observation: int) -> None:
        """Nothing to carry: each decision samples afresh from the episode's belief."""
