"""The paper's scenarios (and the ward, a domain written as PDDL users write) as built-ins, and
the paper's uncertainty generator.

A built-in scenario is a folder with ``domain.pddl``, ``problem.pddl`` and ``scenario.toml``
(entity pools, observation rule, shaping, cell coordinates). The generator picks N candidate
locations per entity from its pool and gives them the paper's probabilities:

- ``low`` variance: each location half as likely as the next (1/15, 2/15, 4/15, 8/15 for N=4);
- ``medium``: each location 75% as likely as the next;
- ``high``: uniform.

The teaser (Figure 1) ships a fixed ``uncertainty.toml``.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from portal_service.errors import ProblemError
from portal_service.model.problem import Problem, ProblemFiles

HERE = Path(__file__).parent
BUILTINS = ("office", "elevator", "teaser", "ward")
VARIANCES = ("low", "medium", "high")
VARIANCE_RATIO = {"low": 0.5, "medium": 0.75, "high": 1.0}
MIN_LOCATIONS, MAX_LOCATIONS = 2, 10


def location_probabilities(n: int, variance: str) -> list[float]:
    """Probabilities of n locations in increasing order: location i has ratio x location i+1."""
    if variance not in VARIANCE_RATIO:
        raise ValueError(f"variance must be one of {', '.join(VARIANCES)}, not {variance!r}")
    if n < 1:
        raise ValueError("at least one location")
    ratio = VARIANCE_RATIO[variance]
    weights = [ratio ** (n - 1 - i) for i in range(n)]
    total = sum(weights)
    return [w / total for w in weights]


def _toml_str(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


@dataclass(frozen=True)
class Noise:
    """A built-in variant's noise: every sensor's miss and false-alarm rate, and the probability
    that a grasp (the scenario's :data:`SLIP_ACTIONS`) has no effect. All 0: the paper's model."""

    miss: float = 0.0
    false_alarm: float = 0.0
    fail: float = 0.0

    def __post_init__(self):
        for name in ("miss", "false_alarm", "fail"):
            value = getattr(self, name)
            if not 0.0 <= value < 1.0:
                raise ValueError(f"{name.replace('_', '-')} must be a probability in [0, 1), not {value}")

    def __bool__(self) -> bool:
        return bool(self.miss or self.false_alarm or self.fail)


# The built-ins' grasps, the actions ``Noise.fail`` makes slip.
SLIP_ACTIONS = {"office": ("grab",), "elevator": ("grab",), "teaser": ("grab",), "ward": ("pick-up",)}


def _with_noise(text: str, name: str, noise: Noise) -> str:
    """An uncertainty text with ``noise`` added: figures on every [[observe]] rule, a failure
    figure for each grasp. Without noise, the text as it was."""
    if not noise:
        return text
    lines = text.rstrip("\n").split("\n")
    out: list[str] = []
    for line in lines:
        out.append(line)
        if line.startswith("reveals = ["):  # the last key of each generated [[observe]] table
            if noise.miss:
                out.append(f"miss = {noise.miss!r}")
            if noise.false_alarm:
                out.append(f"false_alarm = {noise.false_alarm!r}")
    if noise.fail:
        for action in SLIP_ACTIONS[name]:
            out += ["", "[[action]]", f"name = {_toml_str(action)}", f"fail = {noise.fail!r}"]
    return "\n".join(out) + "\n"


def generate_uncertainty(name: str, locations: int, variance: str, seed: int, noise: Noise = Noise()) -> str:
    """The uncertainty.toml text of a variant of a built-in scenario (deterministic in its args)."""
    folder = HERE / name
    if name == "teaser":
        return _with_noise((folder / "uncertainty.toml").read_text(), name, noise)
    if not MIN_LOCATIONS <= locations <= MAX_LOCATIONS:
        raise ValueError(f"locations must be between {MIN_LOCATIONS} and {MAX_LOCATIONS}, not {locations}")
    layout = tomllib.loads((folder / "scenario.toml").read_text())
    rng = np.random.default_rng(seed)
    probs = location_probabilities(locations, variance)
    lines = [f"# Generated: scenario {name}, {locations} locations, {variance} variance, seed {seed}.",
             "# Candidates are listed from least to most likely."]
    for ent in layout["entity"]:
        pool = list(ent["pool"])
        picked = [pool[i] for i in rng.choice(len(pool), size=locations, replace=False)]
        lines += ["", "[[entity]]", f"name = {_toml_str(ent['name'])}", "candidates = ["]
        for cell, p in zip(picked, probs):
            fact = ent["template"].replace("?", cell)
            lines.append(f"  {{ facts = [{_toml_str(fact)}], p = {p!r} }},")
        lines.append("]")
    for rule in layout.get("observe", []):
        reveals = ", ".join(_toml_str(r) for r in rule["reveals"])
        lines += ["", "[[observe]]", f"action = {_toml_str(rule['action'])}", f"reveals = [{reveals}]"]
    if "shaping" in layout:
        sh = layout["shaping"]
        lines += ["", "[shaping]", "subgoals = [" + ", ".join(_toml_str(g) for g in sh["subgoals"]) + "]"]
        for key in ("subgoal_reward", "found_reward", "sense_reward"):
            lines.append(f"{key} = {float(sh[key])!r}")
        lines.append("sense_actions = [" + ", ".join(_toml_str(a) for a in sh["sense_actions"]) + "]")
    return _with_noise("\n".join(lines) + "\n", name, noise)


def builtin_files(name: str, locations: int = 4, variance: str = "low", seed: int = 0,
                  noise: Noise = Noise()) -> ProblemFiles:
    if name not in BUILTINS:
        raise ProblemError(name, f"unknown built-in scenario (choose from {', '.join(BUILTINS)})")
    folder = HERE / name
    text = generate_uncertainty(name, locations, variance, seed, noise)
    label = name if name == "teaser" else f"{name}[locations={locations},variance={variance},seed={seed}]"
    if noise:
        label = label.rstrip("]") + (f",miss={noise.miss:g},false_alarm={noise.false_alarm:g},fail={noise.fail:g}]"
                                     if name != "teaser" else
                                     f"[miss={noise.miss:g},false_alarm={noise.false_alarm:g},fail={noise.fail:g}]")
    return ProblemFiles(folder / "domain.pddl", folder / "problem.pddl",
                        Path(f"<{label}>/uncertainty.toml"), text, folder / "scenario.toml", label)


def load(name: str, locations: int = 4, variance: str = "low", seed: int = 0) -> Problem:
    """A built-in scenario's variant, or a folder, as a grounded problem (see :mod:`.reference`)."""
    from .reference import ProblemRef

    return ProblemRef.named(name, locations, variance, seed).load()


def write_folder(files: ProblemFiles, out: Path) -> Path:
    """Write a problem's three files (and its layout) into a folder a user can edit."""
    out.mkdir(parents=True, exist_ok=True)
    (out / "domain.pddl").write_text(Path(files.domain).read_text())
    (out / "problem.pddl").write_text(Path(files.problem).read_text())
    (out / "uncertainty.toml").write_text(files.uncertainty_text)
    if files.layout is not None:
        (out / "scenario.toml").write_text(Path(files.layout).read_text())
    return out
