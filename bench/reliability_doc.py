"""docs/RELIABILITY.md's fuzz and soak table, made from the committed rows of ``bench.fuzz_soak``:
the prose around it is hand-written, the block between the markers of :mod:`bench.generated_doc`
is this script's.

    python -m bench.reliability_doc [--check] [--doc docs/RELIABILITY.md] [--results docs/results]

Blocks, each named in its marker:

- ``fuzz-soak``: from the newest ``fuzz-soak-*.jsonl`` (names carry the date; the last in name
  order), one table row per case kind (cases, accepted, refused per reason, the accepted tasks'
  results, requests without a reply, the longest reply), then what the summary row says: the
  real tasks' actions alone and under the fuzz, serve's RSS before, at its peak and after, the
  seconds from a cancel's reply to its task's result per kind of work, the command and the
  machine's load;
- ``serve-soak``: every row of every ``serve-soak-*.jsonl`` (``bench.serve_soak``), in file and
  line order: serve's RSS at the start and after each task count read, the last over the first
  read, the tasks' outcomes, the command.
"""

from __future__ import annotations

import statistics
from pathlib import Path

from bench import generated_doc as gd

MODULE = "bench.reliability_doc"
KIND_ORDER = ("random_bytes", "truncation", "garbled", "wrong_type", "oversized", "huge_settings", "cancel_race",
              "flood", "unknown_robot", "wrong_world")
WORK_NAMES = {"at_once": "at once after the submit", "while_loading": "while its problem loads",
              "while_deciding": "while it decides a huge budget"}


def newest(results: Path) -> Path:
    files = sorted(results.glob("fuzz-soak-*.jsonl"))
    if not files:
        raise gd.DocError(f"{results}: no fuzz-soak-*.jsonl (run python -m bench.fuzz_soak)")
    return files[-1]


def _counts(counts: dict) -> str:
    return ", ".join(f"{k} {v}" for k, v in sorted(counts.items())) if counts else "-"


def fuzz_table(path: Path) -> str:
    rows = gd.read_rows(path)
    summaries = [r for r in rows if r.get("kind") == "summary"]
    if len(summaries) != 1:
        raise gd.DocError(f"{path.name}: {len(summaries)} summary rows, expected 1")
    summary = summaries[0]
    kinds = {r["kind"]: r for r in rows if r.get("kind") != "summary"}
    order = [k for k in KIND_ORDER if k in kinds] + sorted(set(kinds) - set(KIND_ORDER))
    try:
        table = gd.table(["kind", "cases", "accepted", "refused, per reason", "accepted tasks ended", "no reply",
                          "longest reply s"],
                         [[f"`{k}`", str(kinds[k]["cases"]), str(kinds[k]["accepted"]), _counts(kinds[k]["refused"]),
                           _counts(kinds[k]["results"]), str(kinds[k]["no_reply"]),
                           gd.fmt(kinds[k]["longest_reply_s"], 3)] for k in order])
        total = sum(kinds[k]["cases"] for k in order)
        no_reply = sum(kinds[k]["no_reply"] for k in order)
        lines = [f"From `docs/results/{path.name}`, written by `{summary['command']}` on {summary['date']} "
                 f"(load average {summary['machine']['load_average_start'][0]:g} at the start, "
                 f"{summary['machine']['load_average_end'][0]:g} at the end, on {summary['machine']['nproc']} cores).",
                 "", *table, "",
                 f"{total} requests in {summary['fuzz_seconds']:g} s, {no_reply} without a reply; the longest reply "
                 f"took {summary['longest_reply_s']:.3f} s. serve's own count of refusals at the end: "
                 f"{_counts(summary['listed_refused'])}.", ""]
        lines += _real_tasks(summary)
        rss, alone = summary["rss_mb"], summary["rss_alone_mb"]
        lines += ["", f"serve's RSS under the fuzz: {rss['before']:g} MB before, {rss['peak']:g} MB at its peak "
                      f"(VmHWM), {rss['after']:g} MB after (with the two real tasks alone: {alone['before']:g}, "
                      f"{alone['peak']:g}, {alone['after']:g} MB)."]
        lines += ["", *gd.table(["cancelled", "cancels", "seconds from the cancel's reply to the result (median, max)"],
                                [[WORK_NAMES.get(work, work), str(len(times)),
                                  f"{statistics.median(times):.3f}, {max(times):.3f}"]
                                 for work, times in sorted(summary["cancel_times"].items())])]
    except (KeyError, TypeError, ValueError, statistics.StatisticsError) as exc:
        raise gd.DocError(f"{path.name}: a row lacks what the table needs ({type(exc).__name__}: {exc})") from None
    return "\n".join(lines) + "\n"


def _real_tasks(summary: dict) -> list[str]:
    rows = []
    for robot, task in sorted(summary["real_tasks"].items()):
        alone, fuzzed = task["alone"], task["under_fuzz"]
        rows.append([robot, f"{alone['outcome']} in {alone['steps']}", f"{fuzzed['outcome']} in {fuzzed['steps']}",
                     "yes" if task["unharmed"] else "no"])
    still = "were still running" if summary["real_tasks_running_after_fuzz"] else "had ended"
    return [f"The two real tasks (POrTAL, 10 iterations per action, seed 1) {still} when the last case was sent:",
            "", *gd.table(["robot", "alone", "under the fuzz", "the same actions"], rows)]


def soak_table(results: Path) -> str:
    files = sorted(results.glob("serve-soak-*.jsonl"))
    if not files:
        raise gd.DocError(f"{results}: no serve-soak-*.jsonl (run python -m bench.serve_soak)")
    rows = []
    try:
        for path in files:
            for row in gd.read_rows(path):
                reads = {k: v for k, v in row["rss_mb"].items() if k != "start"}
                counts = sorted(reads, key=int)
                rows.append([row["date"], row["scenario"], str(row["tasks"]), gd.fmt(row["rss_mb"]["start"], 1),
                             ", ".join(f"{reads[k]:g} ({k})" for k in counts),
                             f"{reads[counts[-1]] / reads[counts[0]]:.2f}", _counts(row["outcomes"]),
                             gd.fmt(row["seconds"], 0), f"`{row['command']}`"])
    except (KeyError, TypeError, ValueError) as exc:
        raise gd.DocError(f"a serve-soak row lacks what the table needs ({type(exc).__name__}: {exc})") from None
    return "\n".join(gd.table(["date", "scenario", "tasks", "RSS MB at start", "RSS MB after N tasks (N)",
                               "last / first", "outcomes", "seconds", "command"], rows)) + "\n"


def blocks(results: Path) -> dict[str, str]:
    return {"fuzz-soak": fuzz_table(newest(results)), "serve-soak": soak_table(results)}


def main() -> int:
    return gd.blocks_main(__doc__.split("\n\n")[0], MODULE, gd.REPO / "docs" / "RELIABILITY.md", blocks)


if __name__ == "__main__":
    gd.run(main)
