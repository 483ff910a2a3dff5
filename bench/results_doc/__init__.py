"""docs/RESULTS.md, made whole from the paper grid's committed results: what was run, how much of
it, the tables and plots, and a verdict on each of the paper's four claims.

    python -m bench.results_doc [--check] [--results docs/results/paper] [--doc docs/RESULTS.md]
        [--figures docs/results] [--costs docs/results]

The data are ``results.jsonl`` (one record per episode) and, when present, ``bounds.jsonl`` (the
references per scenario variant) and ``runs.jsonl`` (each run's machine) of the results folder;
the grid is :func:`portal_service.evaluation.grid.paper_grid` with every algorithm, whether or
not it imports here. Until the grid is whole, a section of its own judges the claims on the
expected-cost rows of ``--costs`` (``expected-cost-*.jsonl``: every world of each variant, at
iteration budgets; :mod:`bench.claims_every_world`). The prose is written here as templates; every number in the doc comes from
the data or from the grid module. A comparison with fewer than 2 paired episodes is not judged.

The plots (PNG beside the doc's folder) need matplotlib, in the ``bench`` extra; without it the
doc is still written and the plots are left as they are, with a note. ``--check`` writes nothing
and exits 1 if the committed doc is not what the data give (the plots are not compared: their
bytes depend on the matplotlib version).

The parts, one job each: the data and the names of cells and settings (:mod:`.data`), the paired
comparisons and their verdict words (:mod:`.comparisons`), the sections' prose templates
(:mod:`.sections`, and the four claims' in :mod:`.verdicts`), the plots (:mod:`.plots`), the
whole doc (:mod:`.document`) and the command line (``__main__``).
"""

from bench.results_doc.data import CORES, Data, hours, load, planned_grid, short
from bench.results_doc.document import build

__all__ = ["build", "load", "Data", "planned_grid", "short", "hours", "CORES"]
