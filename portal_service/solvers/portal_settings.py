"""POrTAL's settings: one documented field per choice, the paper's values as defaults where the paper
gives one (see :mod:`portal_service.solvers.portal` for what each choice means)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class PortalSettings:
    c: float = 20.0
    """UCT exploration constant (paper: 20)."""
    gamma: float = 1.0
    """Discount (paper: none)."""
    k: float = 0.5
    """Expand: N_sim(h) < k * N(h)^alpha (paper: k = 1/2)."""
    alpha: float = 1.0
    """Expand's exponent (paper: alpha = 1)."""
    particles: int = 1000
    """Particles at the root."""
    root_belief: str = "drawn"
    """How a new root's particles come from the episode's belief: "drawn" (``particles`` draws
    with the solver's RNG) or "proportional" (split in proportion to each state's probability,
    the belief to within 1/``particles``: the guarantee of ``widen`` is for the belief the root
    holds, and a draw of 1,000 can tip a choice between two halves of it)."""
    min_particles: int = 20
    """A new root holding fewer (their total weight, with a noisy sensor) is refilled from the
    episode's belief."""
    approx: str = "plan"
    """A new leaf's value: "plan" (a plan from the leaf), "siblings" (mean of valued neighbours) or "zero"."""
    approx_particle: str = "mode"
    """With approx="plan", whose plan values a new leaf: "mode" (its most frequent particle) or
    "sample" (a particle drawn from the leaf's belief with the solver's RNG). The mode of a leaf
    holding many worlds is the world with every entity at its likeliest place, whose plan is
    shorter than the leaf's mean where those places are near: an optimistic value, and the
    more worlds a leaf holds the larger the bias; a sampled particle's plan is an unbiased
    estimate of the mean, with its noise."""
    approx_samples: int = 1
    """With approx_particle="sample": how many particles are drawn (with replacement) and their
    plans' returns averaged; the same unbiased estimate with less noise, at one plan each."""
    leaf: str = "plan"
    """At a non-expandable leaf: "plan" from it, or "stop"."""
    dead_end_value: float = -1000.0
    """Value of a leaf no plan leaves."""
    choose: str = "visits"
    """The real action: "visits" (most N(hb)) or "value" (argmax V(hb), the paper's)."""
    pipeline: bool = False
    """Keep several planning jobs in flight and go on traversing, inserting each plan when it
    returns (with a planner that takes several jobs, a worker pool). It uses the workers best under
    a time budget; the actions then depend on when the jobs return, so a run does not repeat."""
    ponder: bool = False
    """Go on planning while the robot executes an action (the coordinator and serve ask). Under a
    time budget it buys the robot's action time; the iterations it adds depend on that time, so a
    run does not repeat."""
    inform: str = "plans"
    """Which actions an observation node offers: "plans" (Algorithm 1) only those of the plans
    inserted through it; "splits" also, once UCT first chooses there, every action applicable in
    all its particles (the first ``SPLIT_STATES`` distinct ones) whose observation differs
    between two of them. A plan for one known world senses only where it then acts, so a sense
    the optimum makes for a later subgoal (on elevator, standing on a candidate cell of the
    recipient while still looking for the package) is in no plan and Algorithm 1 can never pick
    it (docs/limit.md). "root" offers them at the root only (each node as it becomes the root),
    so the real decision can be a sense while the tree below stays Algorithm 1's."""

    plans: str = "planner"
    """Where a particle's plan comes from: "planner" (Fast Downward, or the worker pool) or
    "state-space" (its world's own state space, by backward Dijkstra, where it closes; the
    planner where it does not: :mod:`.state_space_plans`)."""
    widen: float = 0.0
    """Progressive widening over primitive actions (0: off, Algorithm 1). Besides the actions of
    the plans inserted through it, a node visited N > ``widen_after`` times offers up to
    floor(widen * (N - widen_after)^widen_alpha) more actions of its own, the informative ones
    first (those that tell its particles apart), then the others in index order; each is valued
    as "it, then as the node is now" until a visit plans through it. The paper's last paragraph:
    once the plan branches are in, go on expanding the other actions, so that the tree becomes
    the whole belief tree and the search converges to the optimum (README, "POrTAL's limit")."""
    widen_alpha: float = 0.5
    """The exponent of the widening: how fast, in visits, a node offers its other actions."""
    widen_after: int = 0
    """Visits of a node before it widens: the plans' own actions have it to themselves until then."""

    def __post_init__(self):
        if self.approx not in ("siblings", "plan", "zero"):
            raise ValueError("approx must be 'siblings', 'plan' or 'zero'")
        if self.approx_particle not in ("mode", "sample"):
            raise ValueError("approx_particle must be 'mode' or 'sample'")
        if self.approx_samples < 1 or (self.approx_samples > 1 and self.approx_particle != "sample"):
            raise ValueError("approx_samples must be at least 1, and more than 1 only with approx_particle='sample'")
        if self.leaf not in ("plan", "stop"):
            raise ValueError("leaf must be 'plan' or 'stop'")
        if self.choose not in ("value", "visits"):
            raise ValueError("choose must be 'value' or 'visits'")
        if self.root_belief not in ("drawn", "proportional"):
            raise ValueError("root_belief must be 'drawn' or 'proportional'")
        if self.particles < 1 or self.min_particles < 0:
            raise ValueError("particles must be >= 1 and min_particles >= 0")
        if not self.c >= 0:
            raise ValueError("c must be non-negative")
        if not 0.0 < self.gamma <= 1.0:
            raise ValueError("gamma must be in (0, 1]")
        if self.inform not in ("plans", "splits", "root"):
            raise ValueError("inform must be 'plans', 'splits' or 'root'")
        if self.plans not in ("planner", "state-space"):
            raise ValueError("plans must be 'planner' or 'state-space'")
        if not self.widen >= 0.0 or not 0.0 < self.widen_alpha <= 1.0 or self.widen_after < 0:
            raise ValueError("widen must be >= 0, widen_alpha in (0, 1] and widen_after >= 0")
        for name in ("pipeline", "ponder"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"{name} must be true or false")


# Algorithm 1 as the paper prints it, where the defaults above differ (see portal.py's docstring).
PAPER_SETTINGS = {"approx": "siblings", "choose": "value"}
