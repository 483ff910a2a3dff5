"""The layers of docs/ARCHITECTURE.md hold in the code: every import between packages goes down,
and no module imports another's private names. Read from the source (``ast``), nothing run."""

from __future__ import annotations

import ast
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

# Lowest first; a package may import only packages of a lower rank (and itself).
RANKS = {
    "portal_service": 0, "errors": 0, "defaults": 0, "limits": 0, "journal_lines": 0, "transport": 0,
    "model": 1,
    "seeding": 2, "planning": 2, "scenarios": 2, "viz": 2,
    "limit": 3,
    "solvers": 4, "client": 4,
    "episode": 5, "admission": 5, "testing": 5,
    "runner": 6,
    "evaluation": 7,
    "service": 9,
    "cli": 10,
    "workers": 11, "robot_sim": 11,  # programs of their own, on the library; nothing in it imports them
}


def _unit(module: str) -> str | None:
    parts = module.split(".")
    if parts[0] in ("workers", "robot_sim"):
        return parts[0]
    if parts[0] != "portal_service":
        return None
    return parts[1] if len(parts) > 1 else "portal_service"


def _modules():
    for path in [*REPO.glob("portal_service/**/*.py"), *REPO.glob("workers/*.py"), *REPO.glob("robot_sim/*.py")]:
        parts = path.relative_to(REPO).with_suffix("").parts
        package = parts[:-1] if parts[-1] == "__init__" else parts
        yield ".".join(package), path, path.name == "__init__.py"


def _imports(module: str, path: Path, is_package: bool):
    """(imported module, names) of every import in ``path``."""
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield alias.name, ()
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = module.split(".")
                base = base if is_package else base[:-1]
                base = base[:len(base) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            yield target, tuple(alias.name for alias in node.names)


def test_every_import_between_packages_goes_down():
    upward = []
    for module, path, is_package in _modules():
        src = _unit(module)
        assert src in RANKS, f"{module}: a package the layers do not name ({src})"
        for target, _names in _imports(module, path, is_package):
            dst = _unit(target)
            if dst is None or dst == src:
                continue
            assert dst in RANKS, f"{module} imports {target}: a package the layers do not name"
            if RANKS[dst] >= RANKS[src] and dst != "portal_service":
                upward.append(f"{module} -> {target}")
    assert upward == []


def test_no_module_imports_another_modules_private_names():
    found = [f"{module}: from {target} import {name}" for module, path, is_package in _modules()
             for target, names in _imports(module, path, is_package) for name in names
             if name.startswith("_") and not name.startswith("__")]
    assert found == []


def test_the_check_can_fail(tmp_path):
    """An upward import is seen (the rule is not vacuous)."""
    assert RANKS["model"] < RANKS["solvers"]
    fake = tmp_path / "belief.py"
    fake.write_text("from portal_service.solvers.base import Context\nfrom portal_service.x import _hidden\n")
    imports = list(_imports("portal_service.model.belief", fake, False))
    assert ("portal_service.solvers.base", ("Context",)) in imports and imports[1][1] == ("_hidden",)
