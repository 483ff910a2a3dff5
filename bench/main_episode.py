"""The main job's episode, drawn and weighed: the README's plot and the pictures' overhead.

Runs the main job's episode as ``scripts/main.sh`` does (``portal up``, office, N = 4, low
variance, seed 1, POrTAL, 2 workers, every part a real process on 127.0.0.1) but on an iteration
budget, so it repeats: the same actions on every run. Then

- draws it with ``portal replay REC --plot`` to ``docs/figures/main-episode.png``;
- weighs the picture channels (``portal/<robot>/viz/*``) on its recording, side by side: the
  recording written again by the real recorder from the same messages with its pictures and
  without them (everything else as recorded), alternating which goes first, ``--rounds``
  times; the file's size and the seconds from the first message handed to the recorder until
  its file is closed, per way; and what the coordinator spent on them while the episode ran
  (building, drawing, encoding, publishing: its summary's ``pictures``), beside the episode's
  wall time;
- writes the figures as JSON (``bench/results/main_episode.json``) and, unless ``--no-doc``, the
  generated block ``pictures`` of docs/PERFORMANCE.md.

    python -m bench.main_episode [--iterations 100] [--rounds 5] [--no-doc] [--json PATH]
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

from bench import generated_doc as gd
from bench import machine

from portal_service.transport.keys import parse_viz_key
from portal_service.transport.mcap_reader import Recording
from portal_service.transport.recorder import RAW_ENCODING, Recorder

MODULE = "bench.main_episode"
FIGURE = gd.REPO / "docs" / "figures" / "main-episode.png"
DOC = gd.REPO / "docs" / "PERFORMANCE.md"
PROBLEM = ["--scenario", "office", "--locations", "4", "--variance", "low", "--seed", "1"]


def portal(*args: str, timeout: float = 600) -> subprocess.CompletedProcess:
    done = subprocess.run([sys.executable, "-m", "portal_service.cli", *args], capture_output=True, text=True,
                          timeout=timeout, cwd=gd.REPO)
    if done.returncode != 0:
        raise RuntimeError(f"portal {' '.join(args)} exited {done.returncode}: {done.stderr.strip()[-2000:]}")
    return done


def recorded(path: Path) -> tuple[list, list]:
    """(the raw messages, the pictures) of a recording, each as (topic, bytes, log time), in file
    order; the JSON twins of the raw channels are left out (the recorder makes them again)."""
    raw, pictures = [], []
    for channel, _schema, msg in Recording(path).channel_messages():
        if channel.message_encoding == RAW_ENCODING:
            raw.append((channel.topic, msg.data, msg.log_time))
        elif parse_viz_key(channel.topic) is not None:
            pictures.append((channel.topic, msg.data, msg.log_time))
    return raw, pictures


def rewrite(messages: list, path: Path) -> tuple[float, int]:
    """Write ``messages`` (in log-time order) with the real recorder: (seconds from the first
    message handed to it until its file is closed, the file's size in bytes)."""
    rec = Recorder("robot1", path=path).start()
    start = time.perf_counter()
    for topic, data, log_time in messages:
        if not rec.record(topic, data, log_time):
            raise RuntimeError(f"the recorder refused a message of {topic}")
    rec.stop()
    return time.perf_counter() - start, path.stat().st_size


def weigh(recording: Path, rounds: int, tmp: Path) -> dict:
    raw, pictures = recorded(recording)
    ways = {"with pictures": sorted(raw + pictures, key=lambda r: r[2]), "without pictures": raw}
    seconds: dict[str, list[float]] = {way: [] for way in ways}
    sizes: dict[str, int] = {}
    order = list(ways)
    for i in range(rounds):
        for way in order if i % 2 == 0 else reversed(order):
            took, size = rewrite(ways[way], tmp / f"{way.replace(' ', '-')}-{i}.mcap")
            seconds[way].append(round(took, 4))
            sizes[way] = size
    by_channel: dict[str, dict] = {}
    for topic, data, _t in pictures:
        entry = by_channel.setdefault(parse_viz_key(topic)[1], {"messages": 0, "bytes": 0})
        entry["messages"] += 1
        entry["bytes"] += len(data)
    return {"messages": {"raw": len(raw), "pictures": len(pictures)},
            "payload_bytes": {"raw": sum(len(r[1]) for r in raw), "pictures": sum(len(p[1]) for p in pictures)},
            "pictures_by_channel": by_channel, "file_bytes": sizes, "write_seconds": seconds,
            "recorded_file_bytes": recording.stat().st_size}


def section(result: dict) -> str:
    """The generated block of docs/PERFORMANCE.md: the figures of one run."""
    w = result["weighed"]
    with_, without = "with pictures", "without pictures"
    med = {way: statistics.median(w["write_seconds"][way]) for way in (with_, without)}
    size = w["file_bytes"]
    episode = result["episode"]
    coord = episode["pictures"]
    rounds = len(w["write_seconds"][with_])
    rows = [[way, str(w["messages"]["raw"] + (w["messages"]["pictures"] if way == with_ else 0)),
             f"{size[way] / 1024:.0f}", f"{med[way] * 1000:.0f}",
             ", ".join(f"{s * 1000:.0f}" for s in w["write_seconds"][way])] for way in (with_, without)]
    channels = [[name, str(c["messages"]), f"{c['bytes'] / 1024:.0f}", f"{c['bytes'] / c['messages'] / 1024:.1f}"]
                for name, c in w["pictures_by_channel"].items()]
    added = size[with_] - size[without]
    m = result["machine"]
    lines = [
        _wrap(f"Measured on {result['date'][:10]}, {m['nproc']} cores ({m['cpu_model']}), load average "
              f"{m['load_average_start'][0]} at the start; the episode: {episode['steps']} steps, "
              f"{episode['seconds']:.2f} s of episode wall time, iteration budget {result['iterations']}."), "",
        *gd.table(["recording", "messages", "file, KiB", "write, ms (median)", f"write, ms ({rounds} rounds)"], rows),
        "",
        _wrap(f"Pictures make the file {size[with_] / size[without]:.2f}x as large (+{added / 1024:.0f} KiB, "
              f"{added / episode['steps'] / 1024:.1f} KiB per step) and its writing {med[with_] / med[without]:.2f}x "
              f"as long, on the recorder's own thread. Their payloads, {w['payload_bytes']['pictures'] / 1024:.0f} "
              f"KiB of JSON against {w['payload_bytes']['raw'] / 1024:.0f} KiB for every other message, compress "
              f"well (zstd chunks):"), "",
        *gd.table(["picture channel", "messages", "payload, KiB", "KiB per message"], channels), "",
        _wrap(f"The coordinator spent {coord['seconds'] * 1000:.0f} ms on them in all "
              f"({coord['seconds'] / episode['steps'] * 1000:.1f} ms per step: building the step's view, drawing, "
              f"encoding and publishing), {coord['seconds'] / episode['seconds'] * 100:.1f} % of the episode's wall "
              f"time."),
    ]
    return "\n".join(lines) + "\n"


def _wrap(text: str) -> str:
    return textwrap.fill(text, width=96, break_on_hyphens=False)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--iterations", type=int, default=100, help="POrTAL's iterations per action")
    parser.add_argument("--rounds", type=int, default=5, help="re-recordings of each way")
    parser.add_argument("--no-doc", action="store_true", help="do not write docs/PERFORMANCE.md's block")
    parser.add_argument("--figure", type=Path, default=FIGURE)
    parser.add_argument("--json", help="where the JSON goes (default bench/results/main_episode.json)")
    args = parser.parse_args()
    started = machine.machine()
    with tempfile.TemporaryDirectory(prefix="main-episode-") as tmp:
        tmp = Path(tmp)
        summary = tmp / "up.json"
        portal("up", *PROBLEM, "--algo", "portal", "--workers", "2", "--iterations", str(args.iterations),
               "--out-dir", str(tmp), "--json", str(summary))
        episode = json.loads(summary.read_text())
        recording = Path(episode["recording"])
        shown = portal("replay", str(recording), "--plot", str(args.figure))
        print(shown.stdout.strip(), file=sys.stderr)
        weighed = weigh(recording, args.rounds, tmp)
    result = {"iterations": args.iterations, "figure": str(args.figure.relative_to(gd.REPO))
              if args.figure.is_relative_to(gd.REPO) else str(args.figure),
              "episode": {k: episode[k] for k in ("steps", "cost", "seconds", "reached_goal", "actions", "pictures")},
              "weighed": weighed}
    out = machine.write("main_episode", result, started, args.json)
    if not args.no_doc:
        result = json.loads(out.read_text())
        text = gd.fill_blocks(DOC.read_text(), MODULE, {"pictures": section(result)}, DOC.name)
        gd.write_or_check(DOC, text, check=False)
    return 0


if __name__ == "__main__":
    gd.run(main)
