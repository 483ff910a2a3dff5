"""What names a problem, one type for every caller: :class:`ProblemRef`.

A problem is a built-in scenario with its variant options (candidate locations, variance,
generator seed), a folder a user brings, or the three files' texts inline (what travels to a
worker or to ``portal serve``); with literals that override its ``:init`` (where the robot really
is, what it holds). The command line builds one (``cli/arguments.py``), recordings store it
(:meth:`ProblemRef.record`, read back by :meth:`ProblemRef.from_record`), task messages and task
definitions carry it (:meth:`ProblemRef.wire`, read back by :meth:`ProblemRef.from_wire`, as the
fields of the wire message ``ProblemSource``), and workers and serve load it (:meth:`ProblemRef.load`).

Its content hash (:meth:`ProblemRef.content_hash`) is the hash of the three files as given plus
the overrides: the one name of a task on the wire, the same wherever the problem is loaded.
"""

from __future__ import annotations

import tempfile
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Mapping

from portal_service.errors import ProblemError
from portal_service.model.mutex_groups import mutex_groups
from portal_service.model.problem import Problem, ProblemFiles, content_hash
from portal_service.model.uncertainty import parse_uncertainty

from . import BUILTINS, VARIANCES, Noise, builtin_files
from .sources import override_init

BUILTIN, FOLDER, INLINE = "builtin", "folder", "inline"
FILE_NAMES = ("domain.pddl", "problem.pddl", "uncertainty.toml")


@dataclass(frozen=True)
class ProblemRef:
    """A problem by name (see the module doc). ``name``: the built-in's name, the folder's path,
    or an inline problem's label; ``texts``: an inline problem's domain, problem and uncertainty
    texts; ``locations``, ``variance``, ``seed`` and ``noise``: a built-in's generator options
    (a folder's or an inline problem's noise is its uncertainty file's)."""

    kind: str
    name: str
    locations: int = 4
    variance: str = "low"
    seed: int = 0
    texts: tuple[str, str, str] = ("", "", "")
    init: tuple[str, ...] = ()
    noise: Noise = Noise()

    def __post_init__(self):
        object.__setattr__(self, "init", tuple(literal(f) for f in self.init))
        if self.kind not in (BUILTIN, FOLDER, INLINE):
            raise ValueError(f"unknown problem kind {self.kind!r}")
        if self.kind == BUILTIN and self.name not in BUILTINS:
            raise ProblemError(self.name, f"unknown built-in scenario (choose from {', '.join(BUILTINS)})")
        if self.kind == BUILTIN and self.variance not in VARIANCES:
            raise ValueError(f"variance must be one of {', '.join(VARIANCES)}, not {self.variance!r}")
        if self.kind == INLINE and not all(self.texts):
            raise ValueError("an inline problem needs its domain, problem and uncertainty texts")
        if self.kind != BUILTIN and self.noise:
            raise ValueError("noise options apply to built-in scenarios only; a folder's uncertainty.toml says "
                             "how its sensors and actions fail")

    # ---- the three ways to name one ------------------------------------------------------------

    @classmethod
    def builtin(cls, name: str, locations: int = 4, variance: str = "low", seed: int = 0,
                init: tuple[str, ...] = (), noise: Noise = Noise()) -> "ProblemRef":
        if name == "teaser":  # its candidates are fixed: the generator's other options do not apply
            locations, variance, seed = 4, "low", 0
        return cls(BUILTIN, name, locations, variance, seed, init=tuple(init), noise=noise)

    @classmethod
    def folder(cls, path: str | Path, init: tuple[str, ...] = ()) -> "ProblemRef":
        return cls(FOLDER, str(Path(path).resolve()), init=tuple(init))

    @classmethod
    def inline(cls, domain: str, problem: str, uncertainty: str, label: str = "",
               init: tuple[str, ...] = ()) -> "ProblemRef":
        return cls(INLINE, label, texts=(domain, problem, uncertainty), init=tuple(init))

    @classmethod
    def named(cls, name: str, locations: int = 4, variance: str = "low", seed: int = 0,
              init: tuple[str, ...] = (), noise: Noise = Noise()) -> "ProblemRef":
        """A built-in by its name, else a folder by its path (as the command line names one)."""
        if name in BUILTINS:
            return cls.builtin(name, locations, variance, seed, init, noise)
        if noise:
            raise ValueError(f"{name}: noise options apply to built-in scenarios only; a folder's "
                             "uncertainty.toml says how its sensors and actions fail")
        return cls.folder(name, init)

    def fields(self) -> dict[str, Any]:
        """Its fields as JSON holds them (what a child process is sent)."""
        return {"kind": self.kind, "name": self.name, "locations": self.locations, "variance": self.variance,
                "seed": self.seed, "texts": list(self.texts), "init": list(self.init),
                "noise": [self.noise.miss, self.noise.false_alarm, self.noise.fail]}

    @classmethod
    def from_fields(cls, fields: Mapping[str, Any]) -> "ProblemRef":
        texts = tuple(fields.get("texts", ("", "", "")))
        noise = Noise(*map(float, fields.get("noise", (0.0, 0.0, 0.0))))
        return cls(str(fields["kind"]), str(fields["name"]), int(fields.get("locations", 4)),
                   str(fields.get("variance", "low")), int(fields.get("seed", 0)),
                   (texts[0], texts[1], texts[2]), tuple(fields.get("init", ())), noise)

    def with_init(self, init: tuple[str, ...]) -> "ProblemRef":
        return replace(self, init=tuple(init))

    @property
    def label(self) -> str:
        if self.kind == BUILTIN:
            return builtin_files(self.name, self.locations, self.variance, self.seed, self.noise).label
        return self.name or "<inline>"

    # ---- the files and the problem -------------------------------------------------------------

    def given_files(self, scratch: Path) -> ProblemFiles:
        """The three files as given (an inline problem's written into ``scratch``), before the
        overrides. Raises ProblemError if a folder's files are missing."""
        if self.kind == BUILTIN:
            return builtin_files(self.name, self.locations, self.variance, self.seed, self.noise)
        if self.kind == FOLDER:
            return ProblemFiles.folder(self.name)
        for file_name, text in zip(FILE_NAMES, self.texts):
            (scratch / file_name).write_text(text, encoding="utf-8")
        files = ProblemFiles.folder(scratch)
        return replace(files, layout=None, label=self.label)

    def content_hash(self) -> str:
        """The task's name: the hash of the files as given and the overrides (no grounding)."""
        with tempfile.TemporaryDirectory(prefix="portal-problem-") as tmp:
            files = self.given_files(Path(tmp))
            return content_hash(Path(files.domain).read_bytes(), Path(files.problem).read_bytes(),
                                files.uncertainty_text.encode(), self.init)

    def load(self) -> Problem:
        """The grounded problem; raises ProblemError if it is not a valid one. Inline texts and
        an overridden ``:init`` are written to a scratch folder that lives as long as the problem
        (Fast Downward reads the files when it translates)."""
        tmp = tempfile.TemporaryDirectory(prefix="portal-problem-")
        folder = Path(tmp.name)
        try:
            files = self.given_files(folder)
            if self.init:
                given = Path(files.problem).read_bytes()
                key = content_hash(Path(files.domain).read_bytes(), given, files.uncertainty_text.encode(),
                                   self.init)
                derived = folder / "problem-init.pddl"
                uncertain = [fact for entity in parse_uncertainty(files.uncertainty, files.uncertainty_text).entities
                             for candidate in entity.candidates for fact in candidate.facts]
                derived.write_text(override_init(given.decode("utf-8", errors="replace"), self.init,
                                                 str(files.problem), mutex_groups(files.domain, files.problem),
                                                 uncertain), encoding="utf-8")
                files = replace(files, problem=derived, content_id=key)
            problem = Problem(files)
        except BaseException:
            tmp.cleanup()
            raise
        problem._scratch = tmp  # kept alive with the problem; removed when it is collected
        return problem

    # ---- as a recording stores it -------------------------------------------------------------

    def record(self) -> dict[str, Any]:
        """The fields an ``episode_start`` or ``task_start`` event stores: a built-in by its
        options, a folder by its path, each with the content hash; an inline problem by its hash
        alone (the recording does not hold its files)."""
        out: dict[str, Any] = {"kind": self.kind, "problem": self.name or "<inline>", "init": list(self.init)}
        if self.kind == BUILTIN:
            out.update(locations=self.locations, variance=self.variance, problem_seed=self.seed)
            if self.noise:
                out.update(miss=self.noise.miss, false_alarm=self.noise.false_alarm, fail=self.noise.fail)
        try:
            out["content_hash"] = self.content_hash()
        except (ProblemError, OSError):
            pass  # a folder that went away: the recording still names it
        return out

    @classmethod
    def from_record(cls, detail: Mapping[str, Any]) -> "ProblemRef":
        """The problem a recording names. Recordings made before the kind was recorded name a
        built-in by ``problem`` and its generator ``seed``, a folder by its path. Raises
        ProblemError for an inline problem (its files are not in the recording) and for a folder
        whose files changed since."""
        name = str(detail["problem"])
        kind = str(detail.get("kind") or (BUILTIN if name in BUILTINS else INLINE if detail.get("inline")
                                          else FOLDER))
        init = tuple(str(f) for f in detail.get("init", ()))
        if kind == INLINE:
            raise ProblemError(name, "its problem was sent inline, which the recording does not hold")
        if kind == BUILTIN:
            seed = detail.get("problem_seed", detail.get("seed", 0))
            noise = Noise(*(float(detail.get(k, 0.0)) for k in ("miss", "false_alarm", "fail")))
            ref = cls.builtin(name, int(detail.get("locations", 4)), str(detail.get("variance", "low")), int(seed),
                              init, noise)
        else:
            ref = cls(FOLDER, name, init=init)
        recorded = detail.get("content_hash", detail.get("problem_id"))
        if kind == FOLDER and recorded is not None and recorded != ref.content_hash():
            raise ProblemError(name, f"its files changed since the recording (content hash {ref.content_hash()}, "
                                     f"recorded {recorded})")
        return ref

    # ---- as it travels (the fields of transport's ProblemSource) -----------------------------

    def wire(self) -> dict[str, Any]:
        """The fields of the ``ProblemSource`` message: a folder travels as its three texts."""
        if self.kind == BUILTIN:
            return {"kind": BUILTIN, "name": self.name, "locations": self.locations, "variance": self.variance,
                    "seed": self.seed, "domain": "", "problem": "", "uncertainty": "", "init": self.init,
                    "miss": self.noise.miss, "false_alarm": self.noise.false_alarm, "fail": self.noise.fail}
        texts = self.texts if self.kind == INLINE else _read_folder(Path(self.name))
        label = Path(self.name).name if self.kind == FOLDER else self.name
        return {"kind": INLINE, "name": label, "locations": 0, "variance": "low", "seed": 0,
                "domain": texts[0], "problem": texts[1], "uncertainty": texts[2], "init": self.init}

    @classmethod
    def from_wire(cls, source: Any) -> "ProblemRef":
        """The problem a ``ProblemSource`` message names (any object with its fields)."""
        init = tuple(source.init)
        if source.kind == BUILTIN:
            noise = Noise(getattr(source, "miss", 0.0), getattr(source, "false_alarm", 0.0), getattr(source, "fail", 0.0))
            return cls.builtin(source.name, source.locations, source.variance, source.seed, init, noise)
        return cls.inline(source.domain, source.problem, source.uncertainty, source.name, init)

    # ---- as a child process's command line names it ------------------------------------------

    def argv(self) -> list[str]:
        """The problem options of a ``portal`` command (``--scenario`` and the generator's)."""
        if self.kind == BUILTIN:
            noise: list[str] = []
            for flag, value in (("--miss", self.noise.miss), ("--false-alarm", self.noise.false_alarm),
                                ("--fail", self.noise.fail)):
                if value:
                    noise += [flag, repr(value)]
            return ["--scenario", self.name, "--locations", str(self.locations), "--variance", self.variance, *noise]
        if self.kind == FOLDER:
            return ["--scenario", self.name]
        raise ValueError("an inline problem has no command line")


def literal(text: str) -> str:
    """An override in its one form: ``(not (p a))`` -> ``not p a``; ``(p a)`` -> ``p a``."""
    return " ".join(text.replace("(", " ").replace(")", " ").split())


def _read_folder(folder: Path) -> tuple[str, str, str]:
    texts = []
    for file_name in FILE_NAMES:
        try:
            texts.append((folder / file_name).read_text(encoding="utf-8", errors="replace"))
        except OSError as exc:
            raise ProblemError(folder / file_name, exc.strerror or "cannot be read") from None
    return texts[0], texts[1], texts[2]
