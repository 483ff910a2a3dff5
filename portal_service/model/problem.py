"""A problem as the user brings it: ``domain.pddl``, ``problem.pddl`` and ``uncertainty.toml``.

:class:`Problem` ties the grounded task to the uncertainty: the possible worlds (one candidate
per entity, entities independent, numbered in mixed radix with the last entity fastest), the
observation each ground action reveals, and POMCP's shaping data.
"""

from __future__ import annotations

import hashlib
import itertools
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator, Sequence

import numpy as np

from portal_service.errors import ProblemError
from portal_service.model.grounding import GroundTask, ground, parse_atom
from portal_service.model.observation import AtomNoise, GroundNoise
from portal_service.model.uncertainty import Uncertainty, parse_uncertainty

# Beyond this many worlds the goal-reachability check runs on a seeded sample of worlds.
REACHABILITY_CHECK_MAX_WORLDS = 200_000


@dataclass(frozen=True)
class ProblemFiles:
    domain: Path
    problem: Path
    uncertainty: Path
    uncertainty_text: str  # the file's text (built-in scenarios generate it)
    layout: Path | None = None  # optional scenario.toml with cell coordinates
    label: str = ""
    # The content hash to name the problem by when the files on disk were derived from the given
    # ones (``:init`` overridden): the hash of the given files and the overrides, not of the result.
    content_id: str | None = None

    @classmethod
    def folder(cls, folder: str | Path) -> "ProblemFiles":
        folder = Path(folder)
        if not folder.is_dir():
            raise ProblemError(folder, "not a folder (expected domain.pddl, problem.pddl, uncertainty.toml)")
        unc = folder / "uncertainty.toml"
        if not unc.is_file():
            raise ProblemError(unc, "file not found")
        layout = folder / "scenario.toml"
        return cls(folder / "domain.pddl", folder / "problem.pddl", unc,
                   unc.read_text(encoding="utf-8", errors="replace"),
                   layout if layout.is_file() else None, str(folder))


def content_hash(domain: bytes, problem: bytes, uncertainty: bytes, init: Sequence[str] = ()) -> str:
    """A problem's content hash (16 hex digits): of its three files as given and, when there are
    any, the literals that override its ``:init``, so the same files with the same overrides are
    the same task wherever they are loaded."""
    digest = hashlib.sha256()
    for part in (domain, problem, uncertainty):
        digest.update(hashlib.sha256(part).digest())
    if init:
        digest.update(hashlib.sha256("\n".join(init).encode()).digest())
    return digest.hexdigest()[:16]


def reveal_mask(task: GroundTask, binding: dict[str, str], pred: str, args: Sequence[str]) -> int:
    """The fluent atoms a ``reveals`` pattern matches for one ground action: its parameters
    bound by ``binding``, any other variable free (over all objects), constants as written."""
    mask = 0
    for atom, index in task.atom_index.items():
        apred, aargs = parse_atom(atom)
        if apred != pred:
            continue
        free: dict[str, str] = {}
        ok = True
        for pat, val in zip(args, aargs):
            if pat in binding:
                ok = binding[pat] == val
            elif pat.startswith("?"):
                ok = free.setdefault(pat, val) == val
            else:
                ok = pat == val
            if not ok:
                break
        if ok:
            mask |= 1 << index
    return mask


def _type_ok(task: GroundTask, obj: str, typ: str) -> bool:
    return obj in task.type_objects.get(typ, ())


class Problem:
    """The grounded task plus the possible worlds and the observation rule."""

    def __init__(self, files: ProblemFiles):
        self.files = files
        self.uncertainty: Uncertainty = parse_uncertainty(files.uncertainty, files.uncertainty_text)
        unc_path = files.uncertainty
        union = [f for e in self.uncertainty.entities for c in e.candidates for f in c.facts]
        uncertain_preds = sorted({parse_atom(f)[0] for f in union})
        self.task: GroundTask = self._ground(files, union, uncertain_preds)
        task = self.task
        self._check_atoms(unc_path, union)

        # Candidate masks: entity i, candidate j -> bitmask of its facts.
        self.candidate_masks: list[list[int]] = []
        self.candidate_probs: list[np.ndarray] = []
        for ent in self.uncertainty.entities:
            masks = []
            for cand in ent.candidates:
                for fact in cand.facts:
                    if task.known_init >> task.atom_index[fact] & 1:
                        raise ProblemError(unc_path, f"entity {ent.name!r}: {fact} is already true in "
                                                     f"{Path(files.problem).name}'s :init; an uncertain fact must not be")
                masks.append(task.state_of(cand.facts))
            self.candidate_masks.append(masks)
            self.candidate_probs.append(np.array([c.p for c in ent.candidates], dtype=float))
        self.radix = tuple(len(m) for m in self.candidate_masks)
        self.n_worlds = math.prod(self.radix)
        # Bits any candidate may set: the part of a state that differs between worlds initially.
        self.uncertain_mask = 0
        for masks in self.candidate_masks:
            for m in masks:
                self.uncertain_mask |= m

        self._rule_masks: list[list[tuple[int, int]]] = [[] for _ in task.actions]  # action -> (rule, its mask)
        self.observation_masks: tuple[int, ...] = self._observation_masks(unc_path)
        self.sense_action_mask, self.subgoal_mask = self._shaping_masks(unc_path)
        self._check_failures(unc_path)
        # How sensors and actions fail (None: they do not): the observation model's figures.
        self.noise: GroundNoise | None = self.ground_noise() if self.uncertainty.noisy else None
        self.coords: dict[str, tuple[float, float]] = self._load_coords(files.layout)
        self._check_goal_reachable()
        self.problem_id = files.content_id or content_hash(
            Path(files.domain).read_bytes(), Path(files.problem).read_bytes(), files.uncertainty_text.encode())

    # ---- construction -------------------------------------------------------------------------

    @staticmethod
    def _ground(files: ProblemFiles, union: list[str], preds: list[str]) -> GroundTask:
        # Uncertain atoms are checked against the parsed task before grounding, which would
        # otherwise fail obscurely on an unknown predicate or a wrong arity.
        from portal_service.model.grounding import load_fd_task

        fd_task = load_fd_task(files.domain, files.problem)
        arity = {p.name: len(p.arguments) for p in fd_task.predicates}
        objects = {o.name for o in fd_task.objects}
        derived = {a.name for a in fd_task.axioms}
        for fact in union:
            pred, args = parse_atom(fact)
            if pred not in arity:
                raise ProblemError(files.uncertainty, f"{fact}: unknown predicate {pred!r} "
                                                      f"(not declared in {Path(files.domain).name})")
            if pred in derived:
                raise ProblemError(files.uncertainty, f"{fact}: {pred} is a derived predicate (:derived); it "
                                                      "follows from the other facts, so it cannot be uncertain")
            if len(args) != arity[pred]:
                raise ProblemError(files.uncertainty, f"{fact}: {pred} takes {arity[pred]} arguments, not {len(args)}")
            for arg in args:
                if arg not in objects:
                    raise ProblemError(files.uncertainty, f"{fact}: unknown object {arg!r}")
        return ground(files.domain, files.problem, union, preds, task=fd_task)

    def _check_atoms(self, path: Path, union: Sequence[str]) -> None:
        task = self.task
        for fact in union:
            pred, args = parse_atom(fact)
            types = task.predicates[pred]
            if len(args) != len(types):
                raise ProblemError(path, f"{fact}: {pred} takes {len(types)} arguments, not {len(args)}")
            for arg, typ in zip(args, types):
                if arg not in task.objects:
                    raise ProblemError(path, f"{fact}: unknown object {arg!r}")
                if not _type_ok(task, arg, typ):
                    raise ProblemError(path, f"{fact}: object {arg!r} is not of type {typ}")
            if fact not in task.atom_index:
                raise ProblemError(path, f"{fact}: no action can ever use or change this fact")

    def _observation_masks(self, path: Path) -> tuple[int, ...]:
        task = self.task
        masks = [0] * len(task.actions)
        for rule_index, rule in enumerate(self.uncertainty.observe):
            schema = task.schemas.get(rule.action)
            if schema is None:
                raise ProblemError(path, f"observe: unknown action {rule.action!r}")
            params = [p for p, _t in schema.parameters]
            patterns = []
            for reveal in rule.reveals:
                pred, args = parse_atom(reveal)
                if pred not in task.predicates:
                    raise ProblemError(path, f"observe {rule.action}: {reveal}: unknown predicate {pred!r}")
                if len(args) != len(task.predicates[pred]):
                    raise ProblemError(path, f"observe {rule.action}: {reveal}: {pred} takes "
                                             f"{len(task.predicates[pred])} arguments")
                for a in args:
                    if not a.startswith("?") and a not in task.objects:
                        raise ProblemError(path, f"observe {rule.action}: {reveal}: unknown object {a!r}")
                patterns.append((pred, args))
            for action in task.actions:
                if action.schema != rule.action:
                    continue
                binding = dict(zip(params, action.args))
                mask = 0
                for pred, args in patterns:
                    mask |= reveal_mask(task, binding, pred, args)
                masks[action.index] |= mask
                self._rule_masks[action.index].append((rule_index, mask))
        return tuple(masks)

    def _check_failures(self, path: Path) -> None:
        for failure in self.uncertainty.failures:
            if failure.action not in self.task.schemas:
                raise ProblemError(path, f"action {failure.action!r}: unknown action schema")

    def ground_noise(self, miss: float | None = None, false_alarm: float | None = None, fail: float | None = None,
                     fail_schemas: Sequence[str] = ()) -> GroundNoise:
        """The observation model's figures per ground action: the uncertainty file's, or with
        ``miss``, ``false_alarm`` or ``fail`` given, those figures for every rule (a robot whose
        sensor is not the one the model says). An atom two rules of one action reveal takes the
        first rule's figures (in the file's order). ``fail`` applies to the schemas the file
        gives a failure figure and to ``fail_schemas``."""
        rules = self.uncertainty.observe
        failing = {f.action: f.fail for f in self.uncertainty.failures}
        if fail is not None:
            failing = {name: fail for name in (*failing, *fail_schemas)}
        fails, atoms = [], []
        for action in self.task.actions:
            fails.append(float(failing.get(action.schema, 0.0)))
            noisy, seen = [], 0
            for rule_index, mask in self._rule_masks[action.index]:
                rule = rules[rule_index]
                m = rule.miss if miss is None else miss
                f = rule.false_alarm if false_alarm is None else false_alarm
                fresh = mask & ~seen
                seen |= mask
                if m or f:
                    while fresh:
                        low = fresh & -fresh
                        noisy.append(AtomNoise(low.bit_length() - 1, m, f))
                        fresh ^= low
            atoms.append(tuple(sorted(noisy, key=lambda a: a.atom)))
        return GroundNoise(tuple(fails), tuple(atoms))

    def _shaping_masks(self, path: Path) -> tuple[int, int]:
        shaping = self.uncertainty.shaping
        if shaping is None:
            return 0, 0
        sense = 0
        for name in shaping.sense_actions:
            if name not in self.task.schemas:
                raise ProblemError(path, f"shaping.sense_actions: unknown action {name!r}")
        for action in self.task.actions:
            if action.schema in shaping.sense_actions:
                sense |= 1 << action.index
        sub = 0
        for goal in shaping.subgoals:
            if goal not in self.task.atom_index:
                raise ProblemError(path, f"shaping.subgoals: {goal} is not a fact any action can change")
            sub |= 1 << self.task.atom_index[goal]
        return sense, sub

    @staticmethod
    def _load_coords(layout: Path | None) -> dict[str, tuple[float, float]]:
        if layout is None:
            return {}
        try:
            data = tomllib.loads(layout.read_text())
        except tomllib.TOMLDecodeError as exc:
            raise ProblemError(layout, f"invalid TOML: {exc}") from None
        cells = data.get("cells", {})
        out = {}
        for name, xy in cells.items():
            if not (isinstance(xy, list) and len(xy) == 2 and all(isinstance(v, (int, float)) for v in xy)):
                raise ProblemError(layout, f"cells.{name}: expected [x, y]")
            out[name.lower()] = (float(xy[0]), float(xy[1]))
        return out

    def _check_goal_reachable(self) -> None:
        """Refuse a problem whose goal is unreachable in some world (delete-relaxed, so sound).

        All worlds are checked at once: ``reach[i]`` is an int whose bit w says atom i is
        relaxed-reachable in world w, so one pass over the actions advances every world.
        """
        task = self.task
        if self.n_worlds <= REACHABILITY_CHECK_MAX_WORLDS:
            worlds = list(range(self.n_worlds))
        else:
            worlds = sorted(np.random.default_rng(0).choice(self.n_worlds, REACHABILITY_CHECK_MAX_WORLDS,
                                                            replace=False).tolist())
        everyone = (1 << len(worlds)) - 1
        reach = [0] * task.n_atoms
        for column, w in enumerate(worlds):
            state = self.initial_state(w)
            bit = 1 << column
            while state:
                low = state & -state
                reach[low.bit_length() - 1] |= bit
                state ^= low
        rules = task.relaxed_rules()
        pre_atoms = [[i for i in range(task.n_atoms) if pre >> i & 1] for pre, _add in rules]
        add_atoms = [[i for i in range(task.n_atoms) if add >> i & 1] for _pre, add in rules]
        changed = True
        while changed:
            changed = False
            for pres, adds in zip(pre_atoms, add_atoms):
                enabled = everyone
                for i in pres:
                    enabled &= reach[i]
                    if not enabled:
                        break
                if not enabled:
                    continue
                for i in adds:
                    if enabled & ~reach[i]:
                        reach[i] |= enabled
                        changed = True
        goal_ok = everyone
        for i in range(task.n_atoms):
            if task.goal_pos >> i & 1:
                goal_ok &= reach[i]
        if goal_ok != everyone:
            column = (~goal_ok & everyone).bit_length() - 1
            bad = worlds[column]
            atoms = ", ".join(self.world_facts(bad))
            raise ProblemError(self.files.problem, f"the goal is unreachable in world {bad} ({atoms})")

    # ---- worlds -------------------------------------------------------------------------------

    def world_choice(self, index: int) -> tuple[int, ...]:
        if not 0 <= index < self.n_worlds:
            raise IndexError(f"world index {index} out of range 0..{self.n_worlds - 1}")
        digits = []
        for r in reversed(self.radix):
            index, d = divmod(index, r)
            digits.append(d)
        return tuple(reversed(digits))

    def world_index(self, choice: Sequence[int]) -> int:
        index = 0
        for d, r in zip(choice, self.radix):
            index = index * r + d
        return index

    def world_probability(self, index: int) -> float:
        return float(math.prod(p[d] for p, d in zip(self.candidate_probs, self.world_choice(index))))

    def world_facts(self, index: int) -> list[str]:
        out = []
        for ent, d in zip(self.uncertainty.entities, self.world_choice(index)):
            out.extend(ent.candidates[d].facts)
        return out

    def initial_state(self, index: int) -> int:
        state = self.task.known_init
        for masks, d in zip(self.candidate_masks, self.world_choice(index)):
            state |= masks[d]
        return self.task.derive(state)

    def iter_worlds(self) -> Iterator[tuple[int, float, int]]:
        """Every world as (index, probability, initial state), in index order."""
        for index, choice in enumerate(itertools.product(*(range(r) for r in self.radix))):
            state = self.task.known_init
            p = 1.0
            for masks, probs, d in zip(self.candidate_masks, self.candidate_probs, choice):
                state |= masks[d]
                p *= probs[d]
            yield index, float(p), self.task.derive(state)

    def sample_world(self, rng: np.random.Generator) -> int:
        """Draw a true world from the prior (each entity independently)."""
        choice = [int(rng.choice(len(p), p=p / p.sum())) for p in self.candidate_probs]
        return self.world_index(choice)

    def describe(self) -> dict:
        task = self.task
        return {
            "domain": task.domain_name,
            "objects": len(task.objects),
            "fluent_atoms": task.n_atoms,
            "ground_actions": len(task.actions),
            "uncertain_entities": [
                {"name": e.name, "candidates": len(e.candidates)} for e in self.uncertainty.entities
            ],
            "worlds": self.n_worlds,
        }


def load_problem(folder: str | Path) -> Problem:
    return Problem(ProblemFiles.folder(folder))
