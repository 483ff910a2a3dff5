"""The paper's reward shaping (its Section IV) for POMCP, from a problem's ``[shaping]`` data.

For a step s -a-> s' with observation o, on a history whose entities found so far are ``found``
and whose ground sense actions done so far are ``sensed``:

    r = -cost(a) + subgoal_reward * |subgoal atoms true in s' but not in s|
           + found_reward   * |uncertain entities whose candidate fact o reveals first|
           + sense_reward   * [a is a sense action done for the first time].

An uncertain entity is one with two or more candidates. With ``sense_reward_repeats = true`` every
sense earns the bonus (the paper's literal words). Without shaping (no ``[shaping]`` table, or
POMCP's ``shaping=False``) r = -cost(a). :meth:`RewardShaping.step_reward` is the part that does
not depend on the history (it is cached per state by POMCP); :meth:`RewardShaping.add_bonus` the part
that does, the one place it is computed.
"""

from __future__ import annotations

from portal_service.model.observation import FAILED


class RewardShaping:
    """The shaped rewards of one problem's steps (see the module doc)."""

    def __init__(self, problem, simulator, enabled: bool = True):
        shaping = problem.uncertainty.shaping if enabled else None
        self.shaped = shaping is not None
        self.rewards = tuple(-float(c) for c in simulator.costs)  # minus each action's cost
        self.subgoal_mask = problem.subgoal_mask if shaping else 0
        self.sense_mask = problem.sense_action_mask if shaping else 0
        self.subgoal_reward = shaping.subgoal_reward if shaping else 0.0
        self.found_reward = shaping.found_reward if shaping else 0.0
        self.sense_reward = shaping.sense_reward if shaping else 0.0
        self.sense_repeats = shaping.sense_reward_repeats if shaping else False
        # (entity bit, observation mask of its candidate facts) for the uncertain entities.
        self.entities: list[tuple[int, int]] = []
        for i, masks in enumerate(problem.candidate_masks):
            if len(masks) >= 2:
                union = 0
                for m in masks:
                    union |= m
                self.entities.append((1 << i, union << 1))  # observations hold atoms << 1

    def sense_bit(self, action: int) -> int:
        """The bit of ``action`` in a sensed set if it is a sense action, else 0."""
        return 1 << action if self.sense_mask >> action & 1 else 0

    def revealed(self, observation: int) -> int:
        """Bits of the uncertain entities whose candidate facts an observation reveals."""
        bits = 0
        if observation > FAILED:
            for bit, mask in self.entities:
                if observation & mask:
                    bits |= bit
        return bits

    def step_reward(self, state: int, action: int, nxt: int, observation: int) -> tuple[float, int, int]:
        """The part of a step's reward that does not depend on the history, with what the part
        that does needs: (reward, entities revealed, sense bit). The sense bit is nonzero if the
        action earns the sense bonus when it is the first on its history; with
        ``sense_reward_repeats`` the bonus is in the reward and the bit is 0."""
        r = self.rewards[action]
        if not self.shaped:
            return r, 0, 0
        sense_bit = self.sense_bit(action)
        if self.sense_repeats and sense_bit:
            r += self.sense_reward
            sense_bit = 0
        gained = nxt & ~state & self.subgoal_mask
        if gained:
            r += self.subgoal_reward * gained.bit_count()
        return r, self.revealed(observation), sense_bit

    def add_bonus(self, r: float, revealed: int, sense_bit: int, found: int,
                  sensed: int) -> tuple[float, int, int]:
        """The history-dependent part added to ``r``: (reward, found after, sensed after) for a
        step that reveals ``revealed`` and has sense bit ``sense_bit`` on a history with
        ``found`` and ``sensed`` (the found bonus first, then the sense bonus, so every caller
        adds the same floats in the same order)."""
        if revealed & ~found:
            r += self.found_reward * (revealed & ~found).bit_count()
            found |= revealed
        if sense_bit & ~sensed:
            r += self.sense_reward
            sensed |= sense_bit
        return r, found, sensed

    def reward(self, state: int, action: int, nxt: int, observation: int, found: int,
               sensed: int) -> tuple[float, int, int]:
        """A step's whole shaped reward and the found and sensed sets after it."""
        r, revealed, sense_bit = self.step_reward(state, action, nxt, observation)
        return self.add_bonus(r, revealed, sense_bit, found, sensed)
