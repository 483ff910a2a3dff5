"""The label a benchmark gives a planner, ``ALGO[:ITERATIONS[:NAME=VALUE,...]]``, split into its
parts; one reader for the scripts that run planners and for those that make docs from their rows."""

from __future__ import annotations


def label_parts(label: str) -> tuple[str, str, str]:
    """(name, iterations, settings) of ``ALGO[:ITERATIONS[:NAME=VALUE,...]]``, each text ("" where
    absent)."""
    name, _, rest = label.partition(":")
    iterations, _, settings = rest.partition(":")
    return name, iterations, settings
