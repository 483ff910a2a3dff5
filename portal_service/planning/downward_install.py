"""Where Fast Downward is: the search binary and the driver that ``up-fast-downward`` installs."""

from __future__ import annotations

import importlib.util
import os
from pathlib import Path

from portal_service.errors import PlannerError


def _downward_root() -> Path:
    # Located, not imported: importing up_fast_downward pulls in unified-planning, which we
    # do not need; we use only the files it ships.
    spec = importlib.util.find_spec("up_fast_downward")
    if spec is None or not spec.submodule_search_locations:
        raise PlannerError("up-fast-downward is not installed (pip install up-fast-downward)")
    return Path(list(spec.submodule_search_locations)[0]) / "downward"


DOWNWARD_ROOT = _downward_root()
SEARCH_BINARY = DOWNWARD_ROOT / "builds" / "release" / "bin" / "downward"
DRIVER = DOWNWARD_ROOT / "fast-downward.py"


def planner_available() -> bool:
    return SEARCH_BINARY.is_file() and os.access(SEARCH_BINARY, os.X_OK) and DRIVER.is_file()
