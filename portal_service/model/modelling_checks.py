"""Modelling mistakes that load and run, but not as the modeller meant: ``portal check``'s warnings.

A refused problem raises :class:`~portal_service.errors.ProblemError`; these are problems the
planner can run, where the run would quietly differ from what the files seem to say. Each is
returned as a :class:`ModellingWarning` (file, rule, message); only the CLI prints them.

Rules (``docs/MODELLING.md`` has an example of each):

- ``reveals-unbound``: a ``reveals`` pattern with variables, none of them a parameter of its
  action, that matches hidden facts (candidate facts): one sense reveals them anywhere in the
  world. (A pattern over a flag the action sets by a conditional effect, such as
  ``(spotted ?m)``, matches no candidate fact and is fine.)
- ``reveals-blind``: a ``reveals`` pattern that matches no atom whose truth can differ between
  two possible worlds: its observation is the same in every world, so it tells none apart.
- ``entity-unrevealed``: no ``reveals`` pattern matches an atom that depends on where an
  uncertain entity is: the robot learns it only by actions that fail, or never.
- ``subgoal-already-true``: a shaping subgoal that holds initially in some world: POMCP's
  shaping pays for a subgoal when it becomes true, so in that world it is never paid.
- ``sensor-weak``: an ``[[observe]]`` rule whose miss and false-alarm rates add up to 0.5 or more:
  its report says less than a coin would (at 1 it says nothing at all), so a search may need
  many looks and the expected cost grows without bound as the sum nears 1.
- ``action-unreliable``: an action schema that fails at least half the time: every plan that
  needs it takes twice as many tries on average (1 / (1 - fail)), without bound as fail nears 1.

Which atoms can differ between worlds that the robot has not told apart by failed actions
(:func:`world_dependent_atoms`) is an over-approximation (a fixpoint over the ground actions),
so ``reveals-blind`` and ``entity-unrevealed`` are only said where they certainly hold.
"""

from __future__ import annotations

from dataclasses import dataclass

from portal_service.model.grounding import GroundTask, parse_atom
from portal_service.model.problem import Problem, reveal_mask


@dataclass(frozen=True)
class ModellingWarning:
    file: str
    rule: str
    message: str

    def __str__(self) -> str:
        return f"{self.file}: {self.rule}: {self.message}"


def world_dependent_atoms(task: GroundTask, start: int) -> int:
    """The atoms whose truth may differ between two worlds that differ only in ``start``, after
    the same actions with the same outcomes.

    The robot observes whether an action failed, so along one history of observations an
    action succeeded in both worlds or failed in both, and its unconditional effects are the
    same in both. What may differ: the atoms in ``start``, the effects of a conditional effect
    whose condition may differ, the effects of an action with several precondition variants
    when which one applies may differ, and the heads of axioms whose bodies may differ.
    """
    dependent = start
    changed = True
    while changed:
        before = dependent
        for action in task.actions:
            variants = action.variants()
            if len(variants) > 1 and any((v.pre | v.pre_neg) & dependent for v in variants):
                for v in variants:
                    dependent |= v.add | v.delete
                    for e in v.effects:
                        dependent |= e.add | e.delete
                continue
            for v in variants:
                for e in v.effects:
                    if (e.cond | e.cond_neg) & dependent:
                        dependent |= e.add | e.delete
        for stratum in task.axiom_strata:
            for ax in stratum:
                if (ax.cond | ax.cond_neg) & dependent:
                    dependent |= ax.head
        changed = dependent != before
    return dependent


def _atoms(task: GroundTask, mask: int, limit: int = 3) -> str:
    names = task.atoms_of(mask)
    more = f" and {len(names) - limit} more" if len(names) > limit else ""
    return ", ".join(names[:limit]) + more


def _world(problem: Problem, index: int) -> str:
    return f"world {index} ({' '.join(problem.world_facts(index))})"


def _reveals_rules(problem: Problem, where: str) -> list[ModellingWarning]:
    task = problem.task
    out = []
    dependent = world_dependent_atoms(task, problem.uncertain_mask)
    for rule in problem.uncertainty.observe:
        params = [p for p, _t in task.schemas[rule.action].parameters]
        ground = [a for a in task.actions if a.schema == rule.action]
        for reveal in rule.reveals:
            pred, args = parse_atom(reveal)
            masks = [reveal_mask(task, dict(zip(params, a.args)), pred, args) for a in ground]
            variables = [x for x in args if x.startswith("?")]
            hidden = max((m & problem.uncertain_mask for m in masks), key=int.bit_count, default=0)
            if variables and not set(variables) & set(params) and hidden:
                out.append(ModellingWarning(where, "reveals-unbound", (
                    f"observe {rule.action}: {reveal} uses none of {rule.action}'s parameters "
                    f"({' '.join(params) or 'it has none'}), so {', '.join(variables)} range over all objects: "
                    f"each {rule.action} reveals the hidden facts it matches anywhere in the world "
                    f"({hidden.bit_count()}, e.g. {_atoms(task, hidden)}), wherever the robot is")))
            union = 0
            for mask in masks:
                union |= mask
            if problem.n_worlds > 1 and not union & dependent:
                what = ("matches no fluent atom" if not union else
                        f"matches only atoms that are the same in every world ({_atoms(task, union)})")
                out.append(ModellingWarning(where, "reveals-blind", (
                    f"observe {rule.action}: {reveal} {what}: it can never tell two possible worlds apart "
                    f"(only failed actions can), e.g. {_world(problem, 0)} and {_world(problem, 1)} always "
                    f"look the same through it")))
    return out


def _entity_rule(problem: Problem, where: str) -> list[ModellingWarning]:
    task = problem.task
    revealed = 0
    for mask in problem.observation_masks:
        revealed |= mask
    out = []
    for entity, masks in zip(problem.uncertainty.entities, problem.candidate_masks):
        if len(masks) < 2:
            continue  # one candidate: nothing to reveal
        start = 0
        for m in masks:
            start |= m
        if not world_dependent_atoms(task, start) & revealed:
            out.append(ModellingWarning(where, "entity-unrevealed", (
                f"entity {entity.name!r}: no [[observe]] rule reveals any atom that depends on its candidates "
                f"({_atoms(task, start)}): the robot learns which holds only from actions that fail, or never")))
    return out


def _subgoal_rule(problem: Problem, where: str) -> list[ModellingWarning]:
    shaping = problem.uncertainty.shaping
    if shaping is None:
        return []
    task = problem.task
    out = []
    for goal in shaping.subgoals:
        bit = 1 << task.atom_index[goal]
        world = None
        if task.known_init & bit:
            world = 0
        else:
            for e, masks in enumerate(problem.candidate_masks):
                hit = next((j for j, m in enumerate(masks) if m & bit), None)
                if hit is not None:
                    choice = [0] * len(problem.candidate_masks)
                    choice[e] = hit
                    world = problem.world_index(choice)
                    break
            if world is None and task.derived_mask & bit:
                world = next((i for i, _p, state in problem.iter_worlds() if state & bit), None)
        if world is not None:
            out.append(ModellingWarning(where, "subgoal-already-true", (
                f"shaping.subgoals: {goal} already holds in the initial state of {_world(problem, world)}: "
                f"POMCP's shaping pays subgoal_reward when a subgoal becomes true, so there it is never paid "
                f"(or paid for undoing and redoing it)")))
    return out


def modelling_warnings(problem: Problem) -> list[ModellingWarning]:
    """Every modelling warning of a loaded problem, in a stable order."""
    where = str(problem.files.uncertainty)
    return (_reveals_rules(problem, where) + _entity_rule(problem, where) + _subgoal_rule(problem, where)
            + _noise_rules(problem, where))


WEAK = 0.5  # a sensor's miss + false alarm, or an action's fail, at which a warning is said


def _noise_rules(problem: Problem, where: str) -> list[ModellingWarning]:
    out = []
    for rule in problem.uncertainty.observe:
        if rule.miss + rule.false_alarm >= WEAK:
            out.append(ModellingWarning(where, "sensor-weak", f"observe {rule.action}: miss {rule.miss:g} + false "
                                        f"alarm {rule.false_alarm:g} >= {WEAK:g}: a report tells little, so a "
                                        "search may need many looks (at 1 a report tells nothing)"))
    for failure in problem.uncertainty.failures:
        if failure.fail >= WEAK:
            out.append(ModellingWarning(where, "action-unreliable", f"action {failure.action}: fails {failure.fail:g} "
                                        f"of the time: each use takes {1 / (1 - failure.fail):.3g} tries on average"))
    return out


def noise_lines(problem: Problem) -> list[str]:
    """The sensor and action model as ``portal check`` says it: one line per rule with noise."""
    lines = []
    for rule in problem.uncertainty.observe:
        lines.append(f"sensor {rule.action}: reveals {' '.join(rule.reveals)}; miss {rule.miss:g}, "
                     f"false alarm {rule.false_alarm:g}")
    for failure in problem.uncertainty.failures:
        lines.append(f"action {failure.action}: fails {failure.fail:g} of the time (no effect; the robot sees it)")
    if not problem.uncertainty.noisy:
        lines.append("every sensor is exact and every action succeeds where it applies")
    return lines
