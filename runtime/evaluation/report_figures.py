"""The report page's figures: verdicts by campaign, task scores per test, adaptation metrics and plan quality.

Drawn with matplotlib's Agg backend (imported only when a figure is drawn, so ``arcus --help`` never loads it) and
kept as PNG bytes: :func:`draw_charts` gives :mod:`arcus.runtime.evaluation.report` each figure as a :class:`Chart`, and
the title and reason of each figure there was nothing to draw for.
"""

from __future__ import annotations

import base64
import io
import statistics
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from arcus.runtime.evaluation.results import ResultRow
from arcus.runtime.evaluation.verdicts import PAPER_OBSTACLE, VERDICTS, BudgetQuality, CampaignSummary, TestVerdict

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["LEVEL_COLOURS", "VERDICT_COLOURS", "Chart", "draw_charts"]

#: Colours of the verdicts and the levels, the same in every figure and in the page.
VERDICT_COLOURS = {"pass": "#2e7d32", "degraded": "#f9a825", "fail": "#c62828"}
LEVEL_COLOURS = {"a": "#555555", "b": "#d84315", "c": "#1565c0", "d": "#7b1fa2", "o": "#2e7d32"}
_DPI = 100  # CSS pixels per inch of a figure; the PNG is drawn at twice that for sharp text
_SCALE = 2


@dataclass(frozen=True)
class Chart:
    """One figure of the page: an id for its section, its title and caption, and the PNG."""

    id: str
    title: str
    caption: str
    png: bytes
    width: int  # CSS pixels
    height: int

    @property
    def src(self) -> str:
        """The PNG as a ``data:`` URI."""
        return "data:image/png;base64," + base64.b64encode(self.png).decode("ascii")


def draw_charts(
    verdicts: Sequence[TestVerdict],
    summary: CampaignSummary,
    quality: dict[str, list[BudgetQuality]],
    grouped: dict[str, dict[str, ResultRow]],
    levels: Sequence[str],
) -> tuple[list[Chart], list[dict[str, str]]]:
    """The page's figures, and for each one not drawn its title and why (nothing to draw it from)."""
    charts: list[Chart] = []
    missing: list[dict[str, str]] = []
    drawn = [
        ("verdicts", "Verdicts by campaign", _verdict_figure(summary), "No valid test has a verdict yet."),
        ("scores", "Task score per test", _score_figure(verdicts, grouped), "No test has rows for a, b and c."),
        (
            "adaptation",
            "Adaptation metrics",
            _adaptation_figure(grouped, levels),
            "No run recorded an adaptation or a charge stop.",
        ),
        (
            "quality",
            "Plan quality against o (perfect learning)",
            _quality_figure(quality),
            "No test was finished both by o and by c or d (run the campaign with level o).",
        ),
    ]
    captions = {
        "verdicts": "Left: verdict counts of the valid tests, per campaign (obstacle-only, battery-only, mixed) and "
        "system. Right: the same as shares; beside an obstacle-only campaign, the paper's (73 / 18 / 9 %), which "
        "was obstacle-only.",
        "scores": "Tasks reached over the mission's tasks, per test, at levels a, b and c (numbers as in the table; "
        "grey bands: invalid tests).",
        "adaptation": "Per adaptation: reaction time (problem to running plan, sim s) and planning time (wall ms); "
        "per run: reconfigurations and charge stops.",
        "quality": "Sim time and energy of c and d over o's, on tests both finished, per learning budget: median "
        "(solid) and worst (dashed). 1.0 is as good as perfect learning; the dotted line is 5 % worse.",
    }
    for key, title, fig, why in drawn:
        if fig is None:
            missing.append({"title": title, "why": why})
            continue
        width, height = (int(x * _DPI) for x in fig.get_size_inches())
        charts.append(Chart(key, title, captions[key], _png(fig), width, height))
    return charts, missing


def _figure(width: float, height: float) -> Figure:
    from matplotlib.figure import Figure

    return Figure(figsize=(width, height), dpi=_DPI, layout="constrained")


def _png(fig: Figure) -> bytes:
    buffer = io.BytesIO()
    # No software or date in the PNG's metadata: the same rows give the same bytes.
    fig.savefig(buffer, format="png", dpi=_DPI * _SCALE, metadata={"Software": None})
    return buffer.getvalue()


def _verdict_figure(summary: CampaignSummary) -> Figure | None:
    from matplotlib.ticker import MaxNLocator

    bars: list[tuple[str, dict[str, float], dict[str, int]]] = []
    for kind in ("obstacle", "battery", "mixed"):
        for level, by_kind in summary.systems.items():
            tally = by_kind[kind]
            if tally.judged:
                bars.append((f"{kind}\n{level}", {v: tally.percent(v) for v in VERDICTS}, tally.counts))
    if not bars:
        return None
    fig = _figure(11.0, 4.2)
    counts_ax, share_ax = fig.subplots(1, 2, width_ratios=[1.0, 1.1])
    x = list(range(len(bars)))
    bottom = [0.0] * len(bars)
    for verdict in VERDICTS:
        heights = [float(b[2][verdict]) for b in bars]
        counts_ax.bar(x, heights, bottom=bottom, color=VERDICT_COLOURS[verdict], label=verdict, width=0.65)
        for k, h in enumerate(heights):
            if h:
                counts_ax.text(k, bottom[k] + h / 2, f"{int(h)}", ha="center", va="center", color="white", fontsize=9)
        bottom = [b + h for b, h in zip(bottom, heights, strict=True)]
    counts_ax.set_xticks(x, [b[0] for b in bars], fontsize=9)
    counts_ax.yaxis.set_major_locator(MaxNLocator(integer=True))  # tests are counted whole
    counts_ax.set_ylabel("valid tests")
    counts_ax.set_title("Verdict counts")
    counts_ax.legend(loc="upper right", fontsize=8, frameon=False)
    counts_ax.set_ylim(0, max(bottom) * 1.18 + 0.5)
    ours = [(label, pct) for label, pct, _ in bars]
    # The paper's row (Lincoln Lab's obstacle-only campaign) stands beside campaigns of its kind only.
    beside = any(label.startswith("obstacle") for label, _ in ours)
    shares = [("paper\nobstacle c", PAPER_OBSTACLE), *ours] if beside else ours
    y = list(range(len(shares)))[::-1]
    left = [0.0] * len(shares)
    for verdict in VERDICTS:
        widths = [s[1][verdict] for s in shares]
        share_ax.barh(y, widths, left=left, color=VERDICT_COLOURS[verdict], height=0.65)
        for k, w in enumerate(widths):
            if w >= 6:
                share_ax.text(left[k] + w / 2, y[k], f"{w:.0f}", ha="center", va="center", color="white", fontsize=8)
        left = [a + w for a, w in zip(left, widths, strict=True)]
    share_ax.set_yticks(y, [s[0].replace("\n", " ") for s in shares], fontsize=9)
    if beside:
        share_ax.get_yticklabels()[0].set_fontstyle("italic")
    share_ax.set_xlim(0, 100)
    share_ax.set_xlabel("% of valid tests")
    share_ax.set_title("Shares, beside the paper's obstacle campaign" if beside else "Shares")
    return fig


def _score_figure(verdicts: Sequence[TestVerdict], grouped: dict[str, dict[str, ResultRow]]) -> Figure | None:
    shown = [
        (k, v)
        for k, v in enumerate(verdicts, 1)
        if all(level in grouped[v.test] and grouped[v.test][level].status == "ok" for level in "abc")
    ]
    if not shown:
        return None
    fig = _figure(max(6.0, min(16.0, 1.2 + 0.28 * len(shown))), 3.6)
    ax = fig.subplots()
    x = list(range(len(shown)))
    for k, (_, v) in enumerate(shown):
        if v.validity == "invalid":
            ax.axvspan(k - 0.5, k + 0.5, color="#e6e6e6", zorder=0)
    styles = {"a": ("_", 220, 2.5), "b": ("x", 45, 1.6), "c": ("o", 28, 1.0)}
    offsets = {"a": 0.0, "b": -0.12, "c": 0.12}
    for level, (marker, size, lw) in styles.items():
        scores = []
        for _, v in shown:
            row = grouped[v.test][level]
            scores.append(row.tasks_reached / row.tasks_total if row.tasks_total else 0.0)
        xs = [i + offsets[level] for i in x]
        ax.scatter(xs, scores, marker=marker, s=size, linewidths=lw, color=LEVEL_COLOURS[level], label=level, zorder=3)
    ax.set_xticks(x, [str(k) for k, _ in shown], fontsize=8 if len(shown) <= 40 else 6)
    ax.set_xlim(-0.6, len(shown) - 0.4)
    ax.set_ylim(-0.05, 1.1)
    ax.set_xlabel("test (# in the table)")
    ax.set_ylabel("tasks reached / tasks")
    ax.legend(ncols=3, loc="lower center", bbox_to_anchor=(0.5, 1.0), fontsize=8, frameon=False)
    ax.grid(axis="y", alpha=0.3)
    return fig


def _adaptation_figure(grouped: dict[str, dict[str, ResultRow]], levels: Sequence[str]) -> Figure | None:
    reaction: dict[str, list[float]] = {}
    planning: dict[str, list[float]] = {}
    reconfigurations: dict[str, list[float]] = {}
    stops: dict[str, list[float]] = {}
    for by_level in grouped.values():
        for level, row in by_level.items():
            if row.status != "ok":
                continue
            stops.setdefault(level, []).append(float(row.charge_stops))
            for a in row.adaptations:
                if isinstance(a.get("reaction_sim_s"), int | float):
                    reaction.setdefault(level, []).append(float(a["reaction_sim_s"]))
                if isinstance(a.get("planning_wall_s"), int | float):
                    planning.setdefault(level, []).append(1000.0 * float(a["planning_wall_s"]))
            if row.adaptations or level in ("c", "d", "o"):
                total = sum(int(a.get("reconfigurations") or 0) for a in row.adaptations)
                reconfigurations.setdefault(level, []).append(float(total))
    if not (reaction or planning or any(any(v) for v in stops.values())):
        return None
    fig = _figure(11.0, 6.0)
    axes = fig.subplots(2, 2)
    for ax, data, label in (
        (axes[0][0], reaction, "reaction time per adaptation (sim s)"),
        (axes[0][1], planning, "planning time per adaptation (wall ms)"),
    ):
        shown = [level for level in levels if data.get(level)]
        if shown:
            parts = ax.boxplot([data[level] for level in shown], patch_artist=True, widths=0.5)
            for box, level in zip(parts["boxes"], shown, strict=True):
                box.set_facecolor(LEVEL_COLOURS[level])
                box.set_alpha(0.55)
            ticks = [f"{level}\nn={len(data[level])}, median {statistics.median(data[level]):.3g}" for level in shown]
            ax.set_xticks(range(1, len(shown) + 1), ticks, fontsize=8)
            top = max(max(data[level]) for level in shown)
            ax.set_ylim(0, top * 1.08 if top > 0 else 1.0)
            if top == 0:  # lockstep holds the robot while the loop adapts: no sim time passes
                ax.text(0.5, 0.6, "all 0", ha="center", va="center", transform=ax.transAxes, color="#555")
        else:
            _nothing(ax)
        ax.set_title(label, fontsize=10)
        ax.grid(axis="y", alpha=0.3)
    for ax, data, label in (
        (axes[1][0], reconfigurations, "reconfigurations per run"),
        (axes[1][1], stops, "charge stops per run"),
    ):
        shown = [level for level in levels if data.get(level)]
        if shown:
            means = [statistics.fmean(data[level]) for level in shown]
            ax.bar(range(len(shown)), means, color=[LEVEL_COLOURS[x] for x in shown], alpha=0.75, width=0.55)
            for k, level in enumerate(shown):
                values = data[level]
                ax.text(k, means[k], f"{means[k]:.2g}\n(max {max(values):.0f})", ha="center", va="bottom", fontsize=8)
            ax.set_xticks(range(len(shown)), [f"{x}\n{len(data[x])} runs" for x in shown], fontsize=8)
            ax.set_ylim(0, max(means) * 1.35 + 0.5)
            ax.set_ylabel("mean per run")
        else:
            _nothing(ax)
        ax.set_title(label, fontsize=10)
        ax.grid(axis="y", alpha=0.3)
    return fig


def _nothing(ax: Any) -> None:
    ax.text(0.5, 0.5, "none recorded", ha="center", va="center", transform=ax.transAxes, color="#777")
    ax.set_xticks([])
    ax.set_yticks([])


def _quality_figure(quality: dict[str, list[BudgetQuality]]) -> Figure | None:
    if not quality:
        return None
    fig = _figure(11.0, 3.8)
    time_ax, energy_ax = fig.subplots(1, 2, sharex=True)
    # RoboTest's budgets are uneven (10, 25, 50, 100, ...): one evenly spaced slot each.
    budgets = sorted({q.budget for qs in quality.values() for q in qs})
    slot = {b: k for k, b in enumerate(budgets)}
    for level, qs in quality.items():
        xs = [slot[q.budget] for q in qs]
        colour = LEVEL_COLOURS[level]
        time_ax.plot(xs, [q.time_median for q in qs], "o-", color=colour, label=f"{level} median")
        time_ax.plot(xs, [q.time_worst for q in qs], "s--", color=colour, alpha=0.6, label=f"{level} worst")
        energy = [(slot[q.budget], q.energy_median, q.energy_worst) for q in qs if q.energy_median is not None]
        if energy:
            energy_ax.plot([e[0] for e in energy], [e[1] for e in energy], "o-", color=colour, label=f"{level} median")
            energy_ax.plot([e[0] for e in energy], [e[2] for e in energy], "s--", color=colour, alpha=0.6)
    for ax, label in ((time_ax, "sim time / o's"), (energy_ax, "energy / o's")):
        ax.axhline(1.0, color="#333", lw=0.8)
        ax.axhline(1.05, color="#333", lw=0.8, ls=":")
        ax.set_xticks(range(len(budgets)), [str(b) for b in budgets])
        ax.set_xlim(-0.4, len(budgets) - 0.6)
        ax.set_xlabel("learning budget (measurements)")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    time_ax.set_title("Mission time")
    energy_ax.set_title("Energy")
    time_ax.legend(fontsize=8, frameon=False)
    return fig
