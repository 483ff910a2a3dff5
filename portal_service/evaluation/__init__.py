"""The paper's evaluation (Section IV) as a resumable batch: grid, parallel episodes, plots, table.

- :mod:`~portal_service.evaluation.grid`: the grids as data (``paper``, ``smoke``), the budget
  scale and why it was chosen;
- :mod:`~portal_service.evaluation.episodes`: what a worker process runs (one episode, or the
  reference values of one scenario variant);
- :mod:`~portal_service.evaluation.run`: plan what is missing, run it on a process pool,
  append each result to ``<out>/results.jsonl`` / ``<out>/bounds.jsonl`` as it arrives;
- :mod:`~portal_service.evaluation.cluster`: where the tasks run (local processes, or a
  dask.distributed cluster);
- :mod:`~portal_service.evaluation.store`: the JSON-lines files;
- :mod:`~portal_service.evaluation.report`: the figures and ``results.md`` (:mod:`.plots` and
  :mod:`.tables`, from the statistics of :mod:`.stats`).

``portal bench --grid paper|smoke`` is the command line over :func:`plan_run`, :func:`execute`
and :func:`write_report`.
"""

from portal_service.evaluation.grid import GRID_NAMES, Cell, Grid, Setting, make_grid
from portal_service.evaluation.report import write_report
from portal_service.evaluation.run import EvaluationError, Progress, RunPlan, RunSummary, connect, execute, plan_run

__all__ = ["GRID_NAMES", "Cell", "EvaluationError", "Grid", "Progress", "RunPlan", "RunSummary", "Setting",
           "connect", "execute", "make_grid", "plan_run", "write_report"]
