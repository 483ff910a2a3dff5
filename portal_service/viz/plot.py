"""A plot of one episode (``portal replay FILE --plot out.png``): the map with the path taken, and
below it, per step, each hidden entity's candidate probabilities and the planning work
(iterations, plans, seconds).

The drawing is a pure function of what it is given (:func:`draw_episode`); reading a recording
into that is the caller's. matplotlib is optional (the ``bench`` and ``test`` extras): without it
:class:`PlotUnavailable` says so.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Sequence

from portal_service.model.layout import Layout
from portal_service.viz.pictures import candidate_place
from portal_service.viz.step_view import StepView

WORK_FIELDS = (("iterations", "iterations"), ("planner_calls", "plans"))


class PlotUnavailable(RuntimeError):
    """The plot cannot be drawn here (matplotlib is not installed)."""


def _pyplot():
    try:
        import matplotlib
    except ImportError:
        raise PlotUnavailable("the plot needs matplotlib") from None
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _number(value) -> float | None:
    return float(value) if isinstance(value, (int, float)) and not isinstance(value, bool) else None


def draw_episode(out: str | Path, views: Sequence[StepView], layout: Layout | None,
                 path: Sequence[tuple[float, float]], *, title: str = "") -> Path:
    """Draw one episode to the PNG ``out`` and return its path.

    ``path`` is the robot's positions in order (map coordinates); ``layout`` draws the places and
    the move graph under it (None: the path alone). One panel per entity of the views' belief
    (none when no step carried one) and one of the planning work follow the map."""
    plt = _pyplot()
    entities = sorted({name for view in views for name in view.belief})
    has_work = any(_number(view.stats.get(key)) is not None for view in views for key, _ in WORK_FIELDS) or \
        any(_number(view.stats.get("seconds")) is not None for view in views)
    rows = 1 + len(entities) + (1 if has_work else 0)
    heights = [4.0] + [1.6] * len(entities) + ([1.8] if has_work else [])
    fig, axes = plt.subplots(rows, 1, figsize=(8.0, sum(heights) + 0.6), squeeze=False,
                             gridspec_kw={"height_ratios": heights})
    axes = [a[0] for a in axes]
    _draw_map(axes[0], layout, path, views)
    axes[0].set_title(title or (f"{views[0].robot}, episode {views[0].episode}" if views else "episode"))
    seqs = [view.seq for view in views]
    for ax, name in zip(axes[1:1 + len(entities)], entities):
        _draw_belief(ax, name, views, layout)
    if has_work:
        _draw_work(axes[-1], views)
    for ax in axes[1:]:
        ax.set_xlim(min(seqs, default=0) - 0.5, max(seqs, default=1) + 0.5)
    if len(axes) > 1:
        axes[-1].set_xlabel("step")
    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=90)
    plt.close(fig)
    return out


def _draw_map(ax, layout: Layout | None, path: Sequence[tuple[float, float]], views: Sequence[StepView]) -> None:
    if layout is not None and layout.places:
        for a, b in layout.edges:
            (xa, ya), (xb, yb) = layout.places[a], layout.places[b]
            ax.plot([xa, xb], [ya, yb], color="#c8ccd0", lw=1.0, zorder=1)
        xs = [p[0] for p in layout.places.values()]
        ys = [p[1] for p in layout.places.values()]
        ax.scatter(xs, ys, s=60, marker="s", color="#e4e7ea", edgecolor="#9aa0a6", zorder=2)
        small = len(layout.places) > 30
        for name, (x, y) in layout.places.items():
            ax.annotate(name, (x, y), textcoords="offset points", xytext=(0, -11), ha="center",
                        fontsize=5 if small else 7, color="#555")
        # where the hidden entities may be: each candidate's place, marked at its first probability
        if views and views[0].belief:
            for k, (name, candidates) in enumerate(sorted(views[0].belief.items())):
                for facts, p in candidates:
                    place = candidate_place(layout, facts)
                    if place is not None:
                        x, y = layout.places[place]
                        ax.scatter([x], [y], s=40 + 260 * p, facecolor="none", edgecolor=f"C{k + 2}", lw=1.2, zorder=3)
                ax.scatter([], [], s=60, facecolor="none", edgecolor=f"C{k + 2}", label=f"{name} (prior)")
    if path:
        segments = _offset_segments(path)
        for i, ((x0, y0), (x1, y1)) in enumerate(segments):
            ax.plot([x0, x1], [y0, y1], color="C0", lw=2.0, alpha=0.8, zorder=4,
                    label="path taken" if i == 0 else None)
            ax.annotate("", (x0 + 0.65 * (x1 - x0), y0 + 0.65 * (y1 - y0)), xytext=(x0, y0),
                        arrowprops={"arrowstyle": "-|>", "color": "C0", "lw": 1.0, "mutation_scale": 9}, zorder=5)
        ax.scatter([path[0][0]], [path[0][1]], s=80, color="C2", zorder=6, label="start")
        ax.scatter([path[-1][0]], [path[-1][1]], s=110, marker="*", color="C3", zorder=6, label="end")
    ax.set_aspect("equal", adjustable="datalim")
    ax.margins(0.08)
    ax.set_xticks([])
    ax.set_yticks([])
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="best", fontsize=7, framealpha=0.8)


def _offset_segments(path: Sequence[tuple[float, float]]) -> list[tuple[tuple[float, float], ...]]:
    """The path's moves as segments, each moved sideways (to its left) by how often the same
    pair of places was crossed before, so a way back or a second visit stays visible."""
    crossed: dict[tuple, int] = {}
    out = []
    unit = min((math.dist(a, b) for a, b in zip(path, path[1:]) if a != b), default=1.0)
    for a, b in zip(path, path[1:]):
        if a == b:
            continue
        key = (min(a, b), max(a, b))
        n = crossed.get(key, 0)
        crossed[key] = n + 1
        length = math.dist(a, b)
        shift = 0.12 * unit * n
        dx, dy = -(b[1] - a[1]) / length * shift, (b[0] - a[0]) / length * shift
        out.append(((a[0] + dx, a[1] + dy), (b[0] + dx, b[1] + dy)))
    return out


def _draw_belief(ax, name: str, views: Sequence[StepView], layout: Layout | None) -> None:
    labels: list[str] = []
    for view in views:
        for facts, _p in view.belief.get(name, ()):
            label = (candidate_place(layout, facts) if layout is not None else None) or facts
            if label not in labels:
                labels.append(label)
    for i, label in enumerate(labels):
        xs, ys = [], []
        for view in views:
            probs = {((candidate_place(layout, f) if layout is not None else None) or f): p
                     for f, p in view.belief.get(name, ())}
            if label in probs:
                xs.append(view.seq)
                ys.append(probs[label])
        ax.step(xs, ys, where="post", lw=1.6, label=label, color=f"C{i % 10}")
    ax.set_ylim(-0.05, 1.05)
    ax.set_ylabel(f"P({name})", fontsize=8)
    ax.tick_params(labelsize=7)
    ax.grid(alpha=0.3)
    if labels:
        ax.legend(loc="center left", bbox_to_anchor=(1.0, 0.5), fontsize=6, frameon=False)


def _draw_work(ax, views: Sequence[StepView]) -> None:
    seqs = [view.seq for view in views]
    width = 0.4
    for i, (key, label) in enumerate(WORK_FIELDS):
        values = [_number(view.stats.get(key)) or 0.0 for view in views]
        if any(values):
            ax.bar([s + (i - 0.5) * width for s in seqs], values, width=width, label=label, color=f"C{i}")
    ax.set_ylabel("work", fontsize=8)
    ax.tick_params(labelsize=7)
    seconds = [_number(view.stats.get("seconds")) for view in views]
    if any(s is not None for s in seconds):
        twin = ax.twinx()
        twin.plot(seqs, [s if s is not None else float("nan") for s in seconds], color="C3", marker=".",
                  lw=1.2, label="seconds")
        twin.set_ylabel("seconds", fontsize=8)
        twin.tick_params(labelsize=7)
        twin.set_ylim(bottom=0)
        lines, names = ax.get_legend_handles_labels()
        more, more_names = twin.get_legend_handles_labels()
        ax.legend(lines + more, names + more_names, loc="center left", bbox_to_anchor=(1.1, 0.5), fontsize=6,
                  frameon=False)
    elif ax.get_legend_handles_labels()[0]:
        ax.legend(loc="center left", bbox_to_anchor=(1.0, 0.5), fontsize=6, frameon=False)
