"""POMCP (Silver & Veness 2010) as the paper ran it: UCB1 over a history tree, random rollouts,
particle beliefs at observation nodes, the paper's reward shaping, and tree reuse.

**Search.** Each iteration samples a particle s ~ B(h0) at the root and simulates it down the tree:
at an observation node h with children ha (one per action applicable to the particle; by the
knowability rule every particle of h has the same ones) it picks

    a = argmax_b  Q(hb) + c sqrt(log N(h) / N(hb))          (untried actions first),

steps the simulator (s', o, r) = G(s, a), adds s' to the particle multiset B(hao) and goes on
at hao. When hao is new it is added to the tree and the value of s' is estimated by a rollout
(actions uniformly at random among the applicable ones). Returns are discounted,

    R = sum_{k >= 0} gamma^k r_k,

and the search stops at depth H = ceil(log(epsilon) / log(gamma)) (tree depth plus rollout;
152 for the paper's gamma = 0.97, epsilon = 0.01), or at a goal state, which is terminal with
value 0. A non-goal state without applicable actions is a dead end worth the remaining horizon
of -1 rewards, -(1 - gamma^k) / (1 - gamma). The backup along the simulated path is

    N(h) += 1,  N(ha) += 1,  Q(ha) += (R - Q(ha)) / N(ha).

After the budget the action is argmax_a Q(h0 a) over the tried actions (ties by the RNG).

**Exploration constant** (``exploration``). "fixed" searches with the paper's c = 0.1. Against
returns of tens (-1 per step) it is nearly greedy: the first noisy rollout of an action decides
whether it is ever tried again. "auto" sets c as Silver and Veness (2010) did for their
experiments: c = R_hi - R_lo, the highest minus the lowest return of sample runs of POMCP with
c = 0. Here the sample runs are the first ``calibration`` simulations of the first action, each
return the discounted return from the root (so R_lo is the worst a random rollout did); they
count against that action's budget, and their tree is then discarded so the search proper starts
fresh with the new c, kept for the rest of the episode. A budget smaller than ``calibration`` ends
the sample runs early (c from those it allowed); returns without range keep the fixed c.

**Reward shaping** (the paper's Section IV, from the scenario's ``[shaping]`` data, never per
domain in code: :mod:`.shaping`). "First" (an entity found first, a sense done first) refers to
the simulated history: each observation node keeps the set of entities found and of ground
sense actions done on its history (the root's come from the real history), and rollouts carry
them along. With ``sense_reward_repeats = true`` in ``[shaping]`` every sense earns the bonus
(the paper's literal words; in domains where a cell can be sensed again after any move it turns
sense-move loops into the best return rollouts see: README, "POMCP as run here"). With
``shaping=False`` (or no ``[shaping]`` table) r = -cost(a).

**Under a noisy sensor or slipping actions** (:mod:`portal_service.model.observation`) POMCP is
what it always was, a simulator of the model: each simulated step draws its outcome (a slip, a
missed or false detection) with the solver's RNG, the found bonus counts what the noisy
observation reports, and the particles of a node are those whose simulated observation it was,
so the real step's child holds particles drawn from the posterior.

**Plan rollouts** (``rollout="plan"``, not the paper's baseline, off by default). A new node is
valued by Fast Downward's plan for its particle instead: the plan is walked on the particle with
the same shaped, discounted rewards, cut at the horizon (no plan: a dead end). The particle is a
whole world, so this is the value were the world known, and sensing is worth only its bonus
(what it changes: README, "POMCP as run here").

**Tree reuse.** After the real (a, o) the node h0ao becomes the root with its subtree. If it is
missing or holds fewer than ``min_particles`` particles, the root is refilled with ``particles``
particles from the episode's belief (:class:`WorldBelief`). The lists are compacted to the new
root's subtree only once they hold twice what the last compaction kept (and at least
``COMPACT_MIN_NODES``): a compaction costs in proportion to what it keeps, and with c = 0.1 that
is most of a deep tree every step, where re-rooting alone is free; the same tree either way, so
the same actions.

**Budget.** ``act`` runs iterations while ``Budget.start(first=...)`` allows (iterations, or
seconds; the first action gets the startup factor, 5x). Same seed and iteration budget, same
actions.

**Cost.** The tree is parallel lists indexed by node id (:mod:`.pomcp_tree`), with
per-action-node dicts from observation to child. Each state's transitions
(successor, observation, shaped reward without the found part, entities revealed, goal) are
computed once and cached, and uniform draws come from the RNG in blocks. With c = 0.1 the tree
is nearly greedy and grows into a deep chain, so an iteration is mostly walking the tree (its
cost: docs/PERFORMANCE.md, "Search").
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

from portal_service.model.belief import ParticleBelief
from portal_service.model.simulator import FAILED
from portal_service.planning.result import PlanStatus
from portal_service.solvers.base import Budget, Context, argmax_random
from portal_service.solvers.pomcp_tree import POMCPTree
from portal_service.solvers.shaping import RewardShaping

# Uniform draws are taken from the solver's RNG in blocks (same sequence, far fewer calls).
_UNIFORM_BLOCK = 4096
# States whose transitions the rollouts keep cached (cleared when full).
_TRANSITION_CACHE_SIZE = 200_000
# Sample runs whose returns are this close (relative to their size) have no range to set c from.
_CALIBRATION_TOLERANCE = 1e-9
ROLLOUTS = ("random", "plan")
EXPLORATIONS = ("fixed", "auto")


@dataclass(frozen=True)
class POMCPSettings:
    c: float = 0.1
    """UCB1 exploration constant (the paper's 0.1, chosen for its shaped rewards). With
    ``exploration="auto"`` it is used only if the sample runs' returns have no range."""
    exploration: str = "fixed"
    """How the UCB1 constant is set: "fixed" (``c``, the paper's) or "auto", Silver and Veness's
    rule: c = R_hi - R_lo, the range of the returns of ``calibration`` sample runs with c = 0
    (see the module docstring). "auto" is not the paper's baseline."""
    calibration: int = 200
    """With ``exploration="auto"``: the sample runs (simulations with c = 0) that set c. They are
    part of the first action's budget; their tree is then discarded."""
    gamma: float = 0.97
    """Discount factor."""
    epsilon: float = 0.01
    """Discount threshold: the search horizon is ceil(log(epsilon) / log(gamma)) steps."""
    particles: int = 1000
    """Particles drawn from the exact posterior when the root is (re)filled."""
    shaping: bool = True
    """Use the scenario's reward shaping (subgoals, found entities, sensing); else -1 per step."""
    min_particles: int = 20
    """A reused root with fewer particles than this is refilled from the posterior."""
    rollout: str = "random"
    """How a new node's value is estimated: "random" (the paper's uniform random walk) or "plan":
    Fast Downward's plan for the particle (the world fully known), walked with the shaped,
    discounted rewards. "plan" is not the paper's baseline (see the module docstring)."""

    def __post_init__(self):
        if not 0.0 < self.gamma < 1.0:
            raise ValueError("gamma must be in (0, 1)")
        if not 0.0 < self.epsilon < 1.0:
            raise ValueError("epsilon must be in (0, 1)")
        if self.c < 0:
            raise ValueError("c must be non-negative")
        if self.exploration not in EXPLORATIONS:
            raise ValueError(f"exploration must be one of {', '.join(EXPLORATIONS)}")
        if self.calibration < 1:
            raise ValueError("calibration must be at least 1")
        if self.particles < 1 or self.min_particles < 1:
            raise ValueError("particles and min_particles must be at least 1")
        if self.rollout not in ROLLOUTS:
            raise ValueError(f"rollout must be one of {', '.join(ROLLOUTS)}")

    @property
    def horizon(self) -> int:
        """Maximum search depth, tree plus rollout: the first k with gamma^k <= epsilon."""
        return math.ceil(math.log(self.epsilon) / math.log(self.gamma))


class _Uniforms:
    """The solver's block of uniform draws, as the observation model draws its noise from it."""

    __slots__ = ("solver",)

    def __init__(self, solver):
        self.solver = solver

    def random(self) -> float:
        return self.solver._uniform()


class POMCP:
    """The planner: owns its RNG (the context's) and its tree; reads the episode's belief."""

    name = "pomcp"
    # Re-rooting leaves the old root's other subtrees in the lists until they hold this many
    # observation nodes and twice what the last compaction kept (bench.pomcp_reuse measures it).
    COMPACT_MIN_NODES = 1 << 16
    FORK_SHARES = ("_transition_cache",)  # what a state leads to, by the model alone (see base.fork)

    @staticmethod
    def uses_planner(settings: POMCPSettings) -> bool:
        """Only plan rollouts call Fast Downward; the paper's POMCP needs no planner."""
        return settings.rollout == "plan"

    def __init__(self, settings: POMCPSettings, ctx: Context, budget: Budget):
        if self.uses_planner(settings) and ctx.planner is None:
            raise ValueError("POMCP with rollout=plan needs a planner")
        self.settings = settings
        self.ctx = ctx
        self.budget = budget
        self.problem = ctx.problem
        self.sim = ctx.simulator
        self.model = ctx.model
        self.rng = ctx.rng
        self.belief = ctx.belief  # the episode's; the loop updates it
        self.horizon = settings.horizon
        # The UCB1 constant in use: "auto" sets it after the sample runs of the first action.
        self._c = settings.c
        self._calibrated = settings.exploration == "fixed"
        self._c_fallback = False
        self._first = True
        self._uniforms: list[float] = []
        self._next_uniform = 0
        self._draws = _Uniforms(self)
        self._noisy = not self.model.deterministic
        self._transition_cache: dict[int, tuple[tuple[int, int, float, int, bool, int], ...]] = {}
        self.shaping = RewardShaping(self.problem, self.sim, settings.shaping)
        self._found = 0  # entities found on the real history
        self._sensed = 0  # ground sense actions done on the real history (bit = action index)

        self._rollout = self._plan_rollout if settings.rollout == "plan" else self._random_rollout
        self.tree = POMCPTree()
        self._root = self.tree.new_hnode(self.belief.sample(settings.particles, self.rng), self._found, self._sensed)

    # ---- the tree ---------------------------------------------------------------------------

    def _expand(self, h: int, state: int) -> tuple[int, ...]:
        """Create the action nodes of h, one per action applicable to ``state``."""
        return self.tree.expand(h, self.sim.applicable_actions(state))

    def _compact(self, root: int) -> int:
        """Keep only the subtree under ``root``; returns its new id (0)."""
        self.tree, root = self.tree.compact(root)
        return root

    # ---- random numbers ---------------------------------------------------------------------

    def _uniform(self) -> float:
        if self._next_uniform >= len(self._uniforms):
            self._uniforms = self.rng.random(_UNIFORM_BLOCK).tolist()
            self._next_uniform = 0
        u = self._uniforms[self._next_uniform]
        self._next_uniform += 1
        return u

    # ---- the model with shaping -------------------------------------------------------------

    def reward(self, state: int, action: int, nxt: int, observation: int, found: int,
               sensed: int) -> tuple[float, int, int]:
        """Shaped reward of one step and the found-entity and sensed sets after it (:mod:`.shaping`)."""
        return self.shaping.reward(state, action, nxt, observation, found, sensed)

    def _transitions(self, state: int) -> tuple[tuple[int, int, float, int, bool, int], ...]:
        """Per applicable action, in order: (next state, observation, reward without the
        history-dependent parts, entities revealed, next state is a goal, sense bit: nonzero if
        the action earns the sense bonus the first time on a history), all without noise.
        Cached per state: the search revisits the same states constantly."""
        out = []
        step_reward = self.shaping.step_reward
        for action in self.sim.applicable_actions(state):
            nxt, observation, _r = self.sim.step(state, action)
            r, revealed, sense_bit = step_reward(state, action, nxt, observation)
            out.append((nxt, observation, r, revealed, self.sim.is_goal(nxt), sense_bit))
        entry = tuple(out)
        if len(self._transition_cache) >= _TRANSITION_CACHE_SIZE:
            self._transition_cache.clear()
        self._transition_cache[state] = entry
        return entry

    def _with_noise(self, state: int, action: int, exact: tuple) -> tuple[int, int, float, int, bool, int]:
        """A noise-free transition of the cache with its outcome drawn from the model: a slip
        (no effect, observed failed, no sense bonus) or the sensor's misses and false alarms."""
        nxt, observation, r, revealed, goal, sense_bit = exact
        step = self.model.step(state, action, self._draws)
        if step.observation == observation:
            return exact
        if step.observation == FAILED:
            return state, FAILED, self.shaping.rewards[action], 0, self.sim.is_goal(state), 0
        return nxt, step.observation, r, self.shaping.revealed(step.observation), goal, sense_bit

    def _dead_end(self, depth: int) -> float:
        k = self.horizon - depth
        return -(1.0 - self.settings.gamma ** k) / (1.0 - self.settings.gamma)

    def _plan_rollout(self, state: int, found: int, sensed: int, depth: int) -> float:
        """Discounted shaped return of the particle's own plan from ``state`` at ``depth``: the
        value of ``state`` were the world known, so sensing is worth only its shaping bonus."""
        if self.sim.is_goal(state):
            return 0.0
        result = self.ctx.planner.plan(state)
        if result.status is not PlanStatus.PLAN:
            return self._dead_end(depth)
        gamma = self.settings.gamma
        total, discount = 0.0, 1.0
        for action in result.plan:
            if depth >= self.horizon:
                break
            nxt, observation, _r = self.sim.step(state, action)
            r, found, sensed = self.reward(state, action, nxt, observation, found, sensed)
            total += discount * r
            state = nxt
            discount *= gamma
            depth += 1
        return total

    def _random_rollout(self, state: int, found: int, sensed: int, depth: int) -> float:
        """Discounted shaped return of a uniformly random walk from ``state`` at ``depth``."""
        if self.sim.is_goal(state):
            return 0.0
        gamma = self.settings.gamma
        add_bonus = self.shaping.add_bonus
        cache = self._transition_cache
        horizon = self.horizon
        noisy = self._noisy
        uniforms, k = self._uniforms, self._next_uniform
        total, discount = 0.0, 1.0
        while depth < horizon:
            entry = cache.get(state)
            if entry is None:
                entry = self._transitions(state)
            if not entry:
                total += discount * self._dead_end(depth)
                break
            if k >= len(uniforms):
                uniforms, k = self.rng.random(_UNIFORM_BLOCK).tolist(), 0
            j = int(uniforms[k] * len(entry))
            k += 1
            if noisy:  # the model's draws come from the same block
                self._uniforms, self._next_uniform = uniforms, k
                step = self._with_noise(state, self.sim.applicable_actions(state)[j], entry[j])
                uniforms, k = self._uniforms, self._next_uniform
            else:
                step = entry[j]
            state, _observation, r, revealed, goal, sense_bit = step
            if revealed & ~found or sense_bit & ~sensed:
                r, found, sensed = add_bonus(r, revealed, sense_bit, found, sensed)
            total += discount * r
            if goal:
                break
            discount *= gamma
            depth += 1
        self._uniforms, self._next_uniform = uniforms, k
        return total

    def _select(self, h: int, children: tuple[int, ...]) -> int:
        """Position in ``children`` of the UCB1 choice; untried actions first; ties by the RNG.

        (The same rule as :func:`argmax_random`, inlined: this is the innermost loop.)
        """
        a_n, a_q = self.tree.a_n, self.tree.a_q
        n_h = self.tree.h_n[h]
        scale = self._c * math.sqrt(math.log(n_h)) if n_h > 1 else 0.0
        best = -math.inf
        ties: list[int] = []
        for j, an in enumerate(children):
            n = a_n[an]
            value = math.inf if n == 0 else a_q[an] + scale / math.sqrt(n)
            if value > best:
                best = value
                ties = [j]
            elif value == best:
                ties.append(j)
        if len(ties) == 1:
            return ties[0]
        return ties[int(self._uniform() * len(ties))]

    def _simulate(self, state: int) -> tuple[int, float]:
        """One iteration from the root with particle ``state``; returns the tree depth reached
        and the discounted return of the simulation from the root."""
        sim = self.sim
        tree = self.tree
        gamma = self.settings.gamma
        horizon = self.horizon
        add_bonus = self.shaping.add_bonus
        noisy = self._noisy
        cache = self._transition_cache
        h_children, h_actions, h_belief = tree.h_children, tree.h_actions, tree.h_belief
        a_children = tree.a_children
        h = self._root
        found = tree.h_found[h]
        sensed = tree.h_sensed[h]
        depth = 0
        path: list[tuple[int, int, float]] = []  # (observation node, action node, reward)
        tail = 0.0
        goal = sim.is_goal(state)
        while depth < horizon and not goal:
            children = h_children[h]
            if children is None:
                children = self._expand(h, state)
            if not children:
                tail = self._dead_end(depth)
                break
            j = self._select(h, children)
            an = children[j]
            entry = cache.get(state)
            if entry is None:
                entry = self._transitions(state)
            if len(entry) == len(children) and sim.applicable_actions(state) == h_actions[h]:
                step = self._with_noise(state, h_actions[h][j], entry[j]) if noisy else entry[j]
                nxt, observation, r, revealed, goal, sense_bit = step
                if revealed & ~found or sense_bit & ~sensed:
                    r, found, sensed = add_bonus(r, revealed, sense_bit, found, sensed)
            else:  # this particle disagrees with the node's actions (a domain breaking the rule)
                action = tree.a_action[an]
                nxt, observation, _r = self.model.step(state, action, self._draws) if noisy else sim.step(state, action)
                r, found, sensed = self.reward(state, action, nxt, observation, found, sensed)
                goal = sim.is_goal(nxt)
            path.append((h, an, r))
            depth += 1
            kids = a_children[an]
            if kids is None:
                kids = a_children[an] = {}
            child = kids.get(observation)
            if child is None:
                belief = ParticleBelief()
                belief.add(nxt)
                kids[observation] = tree.new_hnode(belief, found, sensed)
                tail = 0.0 if goal else self._rollout(nxt, found, sensed, depth)
                break
            h_belief[child].add(nxt)
            h, state = child, nxt
        value = tail
        h_n, a_n, a_q = tree.h_n, tree.a_n, tree.a_q
        for h, an, r in reversed(path):
            value = r + gamma * value
            h_n[h] += 1
            n = a_n[an] + 1
            a_n[an] = n
            a_q[an] += (value - a_q[an]) / n
        return depth, value

    # ---- the solver interface ---------------------------------------------------------------

    def act(self) -> tuple[int, dict]:
        """Search from the current history; returns (action, info).

        info: iterations (sample runs included), tree_nodes and action_nodes (the nodes the lists
        hold: the tree, and until the next compaction what earlier roots left; see Tree reuse),
        root_visits, root_particles, max_depth (deepest tree level reached), q and visits (Q and
        N of the tried root actions), exploration_c (the UCB1 constant searched with),
        calibration (sample runs this action, for ``exploration="auto"``), exploration_fallback
        (the sample runs' returns had no range, so the configured c is used), seconds.
        """
        started = time.perf_counter()
        clock = self.budget.start(first=self._first)
        self._first = False
        root = self._root
        tree = self.tree
        belief = tree.h_belief[root]
        if tree.h_children[root] is None:
            self._expand(root, next(iter(belief.counts)))
        iterations = 0
        max_depth = 0
        calibration = 0
        if not self._calibrated:
            # Silver and Veness's sample runs: c = 0, and c := R_hi - R_lo of their returns.
            self._c = 0.0
            lo, hi = math.inf, -math.inf
            while calibration < self.settings.calibration and clock.more():
                depth, value = self._simulate(belief.sample(self.rng))
                lo, hi = min(lo, value), max(hi, value)
                max_depth = max(max_depth, depth)
                calibration += 1
                clock.tick()
            iterations = calibration
            # A budget smaller than the sample runs ends them early: c comes from those it allowed.
            # Returns that differ only by rounding have no range: c falls back to the configured.
            spread = hi - lo if calibration else 0.0
            self._c_fallback = not spread > _CALIBRATION_TOLERANCE * max(1.0, abs(lo), abs(hi))
            self._c = self.settings.c if self._c_fallback else spread
            self._calibrated = True
            if clock.more():  # a fresh tree for the real search, from the same particles
                found, sensed = tree.h_found[root], tree.h_sensed[root]
                self.tree = tree = POMCPTree()
                root = self._root = tree.new_hnode(belief, found, sensed)
                self._expand(root, next(iter(belief.counts)))
        while clock.more():
            depth, _value = self._simulate(belief.sample(self.rng))
            max_depth = max(max_depth, depth)
            iterations += 1
            clock.tick()
        tree = self.tree
        children = tree.h_children[root]
        tried = [an for an in children if tree.a_n[an] > 0]
        if tried:
            best = tried[argmax_random([tree.a_q[an] for an in tried], self.rng)]
        else:
            best = children[int(self.rng.integers(len(children)))]
        info = {
            "iterations": iterations,
            "tree_nodes": len(tree.h_n),
            "action_nodes": len(tree.a_n),
            "root_visits": tree.h_n[root],
            "root_particles": len(belief),
            "max_depth": max_depth,
            "q": {tree.a_action[an]: tree.a_q[an] for an in tried},
            "visits": {tree.a_action[an]: tree.a_n[an] for an in tried},
            "exploration_c": self._c,
            "exploration_fallback": self._c_fallback,
            "calibration": calibration,
            "seconds": time.perf_counter() - started,
        }
        return tree.a_action[best], info

    def update(self, action: int, observation: int) -> None:
        """Advance the real history: reuse the subtree under (action, observation), or refill."""
        self._found |= self.shaping.revealed(observation)
        if self.shaping.shaped:
            self._sensed |= self.shaping.sense_bit(action)
        tree = self.tree
        child = tree.child(self._root, action, observation) if tree.h_children[self._root] else None
        if child is not None and len(tree.h_belief[child]) >= self.settings.min_particles:
            if len(tree.h_n) > max(2 * tree.compacted, self.COMPACT_MIN_NODES):
                self._root = self._compact(child)
            else:
                self._root = child
            return
        self.tree = POMCPTree()
        self._root = self.tree.new_hnode(self.belief.sample(self.settings.particles, self.rng), self._found,
                                         self._sensed)
