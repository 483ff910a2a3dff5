"""The observation model: what the robot observes after an action, and how likely an observation is.

Every user of observations goes through this module: the belief update weighs worlds by
:meth:`ObservationModel.outcome`, the solvers simulate with :meth:`ObservationModel.step`, the
robot simulator draws its observations from :meth:`ObservationModel.step` with a random stream of
its own, and the limit enumerates :meth:`ObservationModel.outcomes`.

The model (docs/MODELLING.md states it for users). After action ``a`` in state ``s``:

- if ``a`` is not applicable in ``s`` it fails: the state does not change and the robot observes
  ``FAILED`` (probability 1);
- if it is applicable, it fails anyway with probability ``fail(a)`` (the action's schema figure):
  the state does not change and the robot observes ``FAILED``;
- otherwise the state becomes ``s' = apply(a, s)`` and the robot observes a set of the atoms
  ``a``'s ``[[observe]]`` rules reveal: each revealed atom that holds in ``s'`` is reported with
  probability ``1 - miss``, each that does not hold with probability ``false_alarm`` (the figures
  of the rule that reveals it), independently per atom.

With every figure 0 (the default) the model is deterministic: the observation is exactly the
revealed atoms that hold in ``s'``, ``outcome`` gives likelihood 1 or 0, and ``step`` draws
nothing from its random stream, so seeded runs are what they were before noise existed.

Observations are ints: bit 0 is the failure flag (``FAILED``), bit ``i + 1`` says atom ``i``
was reported. Two observations are equal exactly when they report the same atoms.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import NamedTuple

FAILED = 1


class Step(NamedTuple):
    state: int
    observation: int
    reward: float


@dataclass(frozen=True)
class AtomNoise:
    """One revealed atom of one ground action that its sensor may get wrong."""

    atom: int  # the atom's index
    miss: float  # P(not reported | holds)
    false_alarm: float  # P(reported | does not hold)


@dataclass(frozen=True)
class GroundNoise:
    """The noise of every ground action: its failure probability and its noisy revealed atoms.

    ``fail[a]`` is P(a has no effect | a applicable); ``atoms[a]`` the revealed atoms of ``a``
    whose figures are not both 0 (the others are reported exactly)."""

    fail: tuple[float, ...]
    atoms: tuple[tuple[AtomNoise, ...], ...]

    @property
    def silent(self) -> bool:
        return not any(self.fail) and not any(self.atoms)


class ObservationModel:
    """The observations of one problem's ground actions, with their noise (none by default)."""

    def __init__(self, simulator, noise: GroundNoise | None = None):
        self.sim = simulator
        self.masks: tuple[int, ...] = simulator.problem.observation_masks
        n = len(self.masks)
        self.noise = noise if noise is not None else GroundNoise((0.0,) * n, ((),) * n)
        if len(self.noise.fail) != n or len(self.noise.atoms) != n:
            raise ValueError("the noise must name every ground action")
        self.deterministic = self.noise.silent
        self._fail = self.noise.fail
        self._noisy = self.noise.atoms
        # Per action: the revealed atoms reported exactly (as an observation mask, << 1).
        self._exact = tuple((mask & ~sum(1 << a.atom for a in atoms)) << 1
                            for mask, atoms in zip(self.masks, self._noisy))

    # ---- the noise-free observation ---------------------------------------------------------

    def observe(self, action: int, state_after: int) -> int:
        """What a successful ``action`` reveals in ``state_after`` when its sensor is exact."""
        return (state_after & self.masks[action]) << 1

    # ---- the generative model -------------------------------------------------------------

    def step(self, state: int, action: int, rng=None) -> Step:
        """(next state, observation, reward) of ``action`` in ``state``, the noise drawn from
        ``rng`` (needed only when the model is not deterministic: a deterministic model draws
        nothing)."""
        step = self.sim.step(state, action)
        if self.deterministic or step.observation == FAILED:
            return step
        fail = self._fail[action]
        if fail and rng.random() < fail:
            return Step(state, FAILED, step.reward)
        return Step(step.state, self._sense(step.observation, action, rng), step.reward)

    def _sense(self, exact: int, action: int, rng) -> int:
        """The exact observation with each noisy atom's report drawn."""
        observation = exact
        for noise in self._noisy[action]:
            bit = 2 << noise.atom
            if exact & bit:
                if noise.miss and rng.random() < noise.miss:
                    observation &= ~bit
            elif noise.false_alarm and rng.random() < noise.false_alarm:
                observation |= bit
        return observation

    # ---- likelihoods -------------------------------------------------------------------------

    def sensor_likelihood(self, observation: int, action: int, state_after: int) -> float:
        """P(observation | ``action`` succeeded and the state after it is ``state_after``)."""
        exact = (state_after & self.masks[action]) << 1
        if observation & ~(self.masks[action] << 1):
            return 0.0  # an atom this action cannot reveal
        if (observation ^ exact) & self._exact[action]:
            return 0.0  # an exactly reported atom disagrees
        p = 1.0
        for noise in self._noisy[action]:
            bit = 2 << noise.atom
            reported = observation & bit
            if exact & bit:
                p *= noise.miss if not reported else 1.0 - noise.miss
            else:
                p *= noise.false_alarm if reported else 1.0 - noise.false_alarm
            if p == 0.0:
                return 0.0
        return p

    def outcome(self, state: int, action: int, observation: int) -> tuple[int, float]:
        """(the state after ``action`` given that the robot observed ``observation``, and the
        likelihood P(observation | state, action)); the likelihood is 0 where the observation
        cannot happen. The state is determined: ``FAILED`` means no effect."""
        step = self.sim.step(state, action)
        if step.observation == FAILED:  # not applicable: it fails for sure
            return state, 1.0 if observation == FAILED else 0.0
        if observation == FAILED:
            return state, self._fail[action]
        if self.deterministic:
            return step.state, 1.0 if observation == step.observation else 0.0
        return step.state, (1.0 - self._fail[action]) * self.sensor_likelihood(observation, action, step.state)

    def outcomes(self, state: int, action: int) -> list[tuple[int, int, float]]:
        """Every (next state, observation, probability) of ``action`` in ``state`` with a
        probability above 0, in a stable order: the exact observation first."""
        step = self.sim.step(state, action)
        if step.observation == FAILED:
            return [(state, FAILED, 1.0)]
        fail = self._fail[action]
        out = []
        if self.deterministic or not self._noisy[action]:
            out.append((step.state, step.observation, 1.0 - fail))
        else:
            noisy = self._noisy[action]
            exact = step.observation
            for flips in itertools.product((False, True), repeat=len(noisy)):
                observation, p = exact, 1.0 - fail
                for flip, noise in zip(flips, noisy):
                    bit = 2 << noise.atom
                    rate = noise.miss if exact & bit else noise.false_alarm
                    p *= rate if flip else 1.0 - rate
                    if flip:
                        observation ^= bit
                if p > 0.0:
                    out.append((step.state, observation, p))
        if fail:
            out.append((state, FAILED, fail))
        return out

    # ---- an observation no world explains ----------------------------------------------------

    def disagreement(self, state: int, action: int, observation: int) -> tuple[int, int]:
        """(the state after ``action`` read as the observation says, how many atoms or flags the
        observation disagrees on with what this state would give without noise): how far a world
        is from explaining an observation the model calls impossible. ``FAILED`` is read as "no
        effect" (the state stays), anything else as "it happened" where the action applies."""
        step = self.sim.step(state, action)
        if observation == FAILED:
            return state, 0 if step.observation == FAILED else 1
        if step.observation == FAILED:
            return state, 1 + (observation >> 1).bit_count()
        return step.state, (observation ^ step.observation).bit_count()
