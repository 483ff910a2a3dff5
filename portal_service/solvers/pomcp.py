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
domain in code): for a step s -a-> s' with observation o,

    r = -cost(a) + subgoal_reward * |subgoal atoms true in s' but not in s|
           + found_reward   * |uncertain entities whose candidate fact o reveals first|
           + sense_reward   * [a is a sense action done for the first time].

"First" refers to the simulated history: each observation node keeps the set of entities found
and of ground sense actions done on its history (the root's come from the real history), and
rollouts carry them along. An uncertain entity is one with two or more candidates. With
``sense_reward_repeats = true`` in ``[shaping]`` every sense earns the bonus (the paper's literal
words; in domains where a cell can be sensed again after any move it turns sense-move loops into
the best return rollouts see: README, "POMCP as run here"). With ``shaping=False`` (or no
``[shaping]`` table) r = -1.

**Plan rollouts** (``rollout="plan"``, not the paper's baseline, off by default). A new node is
valued by Fast Downward's plan for its particle instead: the plan is walked on the particle with
the same shaped, discounted rewards, cut at the horizon (no plan: a dead end). The particle is a
whole world, so this is the value were the world known, and sensing is worth only its bonus.
With it POMCP reaches the goal in every 2-location office and elevator world at 100 iterations
per step, where the random walk does not at 2000 (``tests/test_pomcp.py``).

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

**Cost.** The tree is parallel lists indexed by node id (observation nodes ``_h_*``, action
nodes ``_a_*``), with per-action-node dicts from observation to child. Each state's transitions
(successor, observation, shaped reward without the found part, entities revealed, goal) are
computed once and cached, and uniform draws come from the RNG in blocks. With c = 0.1 the tree
is nearly greedy and grows into a deep chain (to the horizon within a few thousand iterations),
so an iteration is mostly walking the tree (its cost: docs/PERFORMANCE.md, "Search"; its
behaviour on the teaser: README, "POMCP as run here", and ``tests/test_pomcp.py``).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

from portal_service.model.belief import ParticleBelief
from portal_service.model.simulator import FAILED
from portal_service.planning.result import PlanStatus
from portal_service.solvers.base import Budget, Context, argmax_random

# Uniform draws are taken from the solver's RNG in blocks (same sequence, far fewer calls).
_UNIFORM_BLOCK = 4096
# States whose transitions the rollouts keep cached (cleared when full).
_TRANSITION_CACHE_SIZE = 200_000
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
        self.rng = ctx.rng
        self.belief = ctx.belief  # the episode's; the loop updates it
        self.horizon = settings.horizon
        # The UCB1 constant in use: "auto" sets it after the sample runs of the first action.
        self._c = settings.c
        self._calibrated = settings.exploration == "fixed"
        self._first = True
        self._uniforms: list[float] = []
        self._next_uniform = 0
        self._transition_cache: dict[int, tuple[tuple[int, int, float, int, bool], ...]] = {}

        problem = self.problem
        self._rewards = tuple(-float(c) for c in self.sim.costs)
        shaping = problem.uncertainty.shaping if settings.shaping else None
        self._shaped = shaping is not None
        self._subgoal_mask = problem.subgoal_mask if shaping else 0
        self._sense_mask = problem.sense_action_mask if shaping else 0
        self._subgoal_reward = shaping.subgoal_reward if shaping else 0.0
        self._found_reward = shaping.found_reward if shaping else 0.0
        self._sense_reward = shaping.sense_reward if shaping else 0.0
        self._sense_repeats = shaping.sense_reward_repeats if shaping else False
        # (entity bit, observation mask of its candidate facts) for the uncertain entities.
        self._entities: list[tuple[int, int]] = []
        for i, masks in enumerate(problem.candidate_masks):
            if len(masks) >= 2:
                union = 0
                for m in masks:
                    union |= m
                self._entities.append((1 << i, union << 1))  # observations hold atoms << 1
        self._found = 0  # entities found on the real history
        self._sensed = 0  # ground sense actions done on the real history (bit = action index)

        self._rollout = self._plan_rollout if settings.rollout == "plan" else self._random_rollout
        self._reset_tree()
        self._root = self._new_hnode(self.belief.sample(settings.particles, self.rng), self._found, self._sensed)

    # ---- the tree ---------------------------------------------------------------------------

    def _reset_tree(self) -> None:
        self._h_n: list[int] = []
        self._h_belief: list[ParticleBelief] = []
        self._h_found: list[int] = []
        self._h_sensed: list[int] = []
        self._h_children: list[tuple[int, ...] | None] = []  # action node ids, None until expanded
        self._h_actions: list[tuple[int, ...] | None] = []  # their actions
        self._a_n: list[int] = []
        self._a_q: list[float] = []
        self._a_action: list[int] = []
        self._a_children: list[dict[int, int] | None] = []  # observation -> observation node
        self._compacted = 0  # observation nodes the last compaction kept

    def _new_hnode(self, belief: ParticleBelief, found: int, sensed: int) -> int:
        h = len(self._h_n)
        self._h_n.append(0)
        self._h_belief.append(belief)
        self._h_found.append(found)
        self._h_sensed.append(sensed)
        self._h_children.append(None)
        self._h_actions.append(None)
        return h

    def _expand(self, h: int, state: int) -> tuple[int, ...]:
        """Create the action nodes of h, one per action applicable to ``state``."""
        ids = []
        actions = self.sim.applicable_actions(state)
        for action in actions:
            ids.append(len(self._a_n))
            self._a_n.append(0)
            self._a_q.append(0.0)
            self._a_action.append(action)
            self._a_children.append(None)
        children = tuple(ids)
        self._h_children[h] = children
        self._h_actions[h] = actions
        return children

    def _compact(self, root: int) -> int:
        """Keep only the subtree under ``root``; returns its new id (0)."""
        old = (self._h_n, self._h_belief, self._h_found, self._h_sensed, self._h_children, self._h_actions,
               self._a_n, self._a_q, self._a_action, self._a_children)
        h_n, h_belief, h_found, h_sensed, h_children, h_actions, a_n, a_q, a_action, a_children = old
        self._reset_tree()
        mapping = {root: self._new_hnode(h_belief[root], h_found[root], h_sensed[root])}
        queue = [root]
        while queue:
            h = queue.pop()
            new_h = mapping[h]
            self._h_n[new_h] = h_n[h]
            if h_children[h] is None:
                continue
            ids = []
            for an in h_children[h]:
                new_an = len(self._a_n)
                ids.append(new_an)
                self._a_n.append(a_n[an])
                self._a_q.append(a_q[an])
                self._a_action.append(a_action[an])
                kids = a_children[an]
                if kids is None:
                    self._a_children.append(None)
                    continue
                new_kids = {}
                for obs, child in kids.items():
                    new_kids[obs] = mapping[child] = self._new_hnode(h_belief[child], h_found[child],
                                                                     h_sensed[child])
                    queue.append(child)
                self._a_children.append(new_kids)
            self._h_children[new_h] = tuple(ids)
            self._h_actions[new_h] = h_actions[h]
        self._compacted = len(self._h_n)
        return mapping[root]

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
        """Shaped reward of one step and the found-entity and sensed sets after it (module doc)."""
        r, revealed, sense_bit = self._step_reward(state, action, nxt, observation)
        if revealed & ~found:
            r += self._found_reward * (revealed & ~found).bit_count()
            found |= revealed
        if sense_bit & ~sensed:
            r += self._sense_reward
            sensed |= sense_bit
        return r, found, sensed

    def _step_reward(self, state: int, action: int, nxt: int, observation: int) -> tuple[float, int, int]:
        """The part of a step's shaped reward that does not depend on the history, with what
        the history-dependent part needs: (reward, entities revealed, sense bit). The sense bit
        is nonzero if the action earns the sense bonus when it is the first on its history;
        with ``sense_reward_repeats`` the bonus is in the reward and the bit is 0."""
        r = self._rewards[action]  # minus the action's cost
        if not self._shaped:
            return r, 0, 0
        sense_bit = self._sense_bit(action)
        if self._sense_repeats and sense_bit:
            r += self._sense_reward
            sense_bit = 0
        gained = nxt & ~state & self._subgoal_mask
        if gained:
            r += self._subgoal_reward * gained.bit_count()
        return r, self._revealed(observation), sense_bit

    def _sense_bit(self, action: int) -> int:
        """The bit of ``action`` in a sensed set if it is a sense action, else 0."""
        return 1 << action if self._sense_mask >> action & 1 else 0

    def _revealed(self, observation: int) -> int:
        """Bits of the uncertain entities whose candidate facts an observation reveals."""
        bits = 0
        if observation > FAILED:
            for bit, mask in self._entities:
                if observation & mask:
                    bits |= bit
        return bits

    def _transitions(self, state: int) -> tuple[tuple[int, int, float, int, bool, int], ...]:
        """Per applicable action, in order: (next state, observation, reward without the
        history-dependent parts, entities revealed, next state is a goal, sense bit: nonzero if
        the action earns the sense bonus the first time on a history). Cached per state: the
        search revisits the same states constantly."""
        out = []
        for action in self.sim.applicable_actions(state):
            nxt, observation, _r = self.sim.step(state, action)
            r, revealed, sense_bit = self._step_reward(state, action, nxt, observation)
            out.append((nxt, observation, r, revealed, self.sim.is_goal(nxt), sense_bit))
        entry = tuple(out)
        if len(self._transition_cache) >= _TRANSITION_CACHE_SIZE:
            self._transition_cache.clear()
        self._transition_cache[state] = entry
        return entry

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
        found_reward = self._found_reward
        sense_reward = self._sense_reward
        cache = self._transition_cache
        horizon = self.horizon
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
            state, _observation, r, revealed, goal, sense_bit = entry[int(uniforms[k] * len(entry))]
            k += 1
            if revealed & ~found:
                r += found_reward * (revealed & ~found).bit_count()
                found |= revealed
            if sense_bit & ~sensed:
                r += sense_reward
                sensed |= sense_bit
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
        a_n, a_q = self._a_n, self._a_q
        n_h = self._h_n[h]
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
        gamma = self.settings.gamma
        horizon = self.horizon
        found_reward = self._found_reward
        sense_reward = self._sense_reward
        cache = self._transition_cache
        h_children, h_actions, h_belief = self._h_children, self._h_actions, self._h_belief
        a_children = self._a_children
        h = self._root
        found = self._h_found[h]
        sensed = self._h_sensed[h]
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
                nxt, observation, r, revealed, goal, sense_bit = entry[j]
                if revealed & ~found:
                    r += found_reward * (revealed & ~found).bit_count()
                    found |= revealed
                if sense_bit & ~sensed:
                    r += sense_reward
                    sensed |= sense_bit
            else:  # this particle disagrees with the node's actions (a domain breaking the rule)
                action = self._a_action[an]
                nxt, observation, _r = sim.step(state, action)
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
                kids[observation] = self._new_hnode(belief, found, sensed)
                tail = 0.0 if goal else self._rollout(nxt, found, sensed, depth)
                break
            h_belief[child].add(nxt)
            h, state = child, nxt
        value = tail
        h_n, a_n, a_q = self._h_n, self._a_n, self._a_q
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
        calibration (sample runs this action, for ``exploration="auto"``), seconds.
        """
        started = time.perf_counter()
        clock = self.budget.start(first=self._first)
        self._first = False
        root = self._root
        belief = self._h_belief[root]
        if self._h_children[root] is None:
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
            self._c = hi - lo if hi > lo else self.settings.c
            self._calibrated = True
            if clock.more():  # a fresh tree for the real search, from the same particles
                found, sensed = self._h_found[root], self._h_sensed[root]
                self._reset_tree()
                root = self._root = self._new_hnode(belief, found, sensed)
                self._expand(root, next(iter(belief.counts)))
        while clock.more():
            depth, _value = self._simulate(belief.sample(self.rng))
            max_depth = max(max_depth, depth)
            iterations += 1
            clock.tick()
        children = self._h_children[root]
        tried = [an for an in children if self._a_n[an] > 0]
        if tried:
            best = tried[argmax_random([self._a_q[an] for an in tried], self.rng)]
        else:
            best = children[int(self.rng.integers(len(children)))]
        info = {
            "iterations": iterations,
            "tree_nodes": len(self._h_n),
            "action_nodes": len(self._a_n),
            "root_visits": self._h_n[root],
            "root_particles": len(belief),
            "max_depth": max_depth,
            "q": {self._a_action[an]: self._a_q[an] for an in tried},
            "visits": {self._a_action[an]: self._a_n[an] for an in tried},
            "exploration_c": self._c,
            "calibration": calibration,
            "seconds": time.perf_counter() - started,
        }
        return self._a_action[best], info

    def update(self, action: int, observation: int) -> None:
        """Advance the real history: reuse the subtree under (action, observation), or refill."""
        self._found |= self._revealed(observation)
        if self._shaped:
            self._sensed |= self._sense_bit(action)
        child = None
        for an in self._h_children[self._root] or ():
            if self._a_action[an] == action:
                kids = self._a_children[an]
                child = kids.get(observation) if kids else None
                break
        if child is not None and len(self._h_belief[child]) >= self.settings.min_particles:
            if len(self._h_n) > max(2 * self._compacted, self.COMPACT_MIN_NODES):
                self._root = self._compact(child)
            else:
                self._root = child
            return
        self._reset_tree()
        self._root = self._new_hnode(self.belief.sample(self.settings.particles, self.rng), self._found,
                                     self._sensed)
