"""Pictures and tables of ``uavsim maps benchmark``: the capture rate, the tracking rate and the
three outcomes behind them against density, one line per model with its 95 % interval over
layouts, and markdown tables for docs/RESULTS.md.

The planner (``uavsim.planner``, MODEL ``planner``) knows the whole map, so its line is the upper
bound: drawn black and dashed, and, when it was flown, the tables split each model's capture
shortfall into the map's part (the planner misses too: 100 - planner) and the agent's (planner -
model), so the plot and the tables say how much of each failure the map explains."""
from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Sequence

from uavsim.app.density.flying import RATES, layout_rate

TITLES = {"success": "capture rate (success: captured)", "tracking": "tracking rate (1 - collision - out of bounds)",
          "collision": "collision", "out_of_bounds": "out of bounds", "timeout": "timeout"}
NAMES = {"success": "capture rate", "tracking": "tracking rate"}
"""How the tables name the two rates."""
REFERENCE_MAPS = ("simple", "complex")
"""Bundled maps marked on the density axis."""
PLANNER = "planner"
PLANNER_LEGEND = "planner (knows the map: upper bound)"


def reference_densities() -> dict[str, float]:
    """The covered fraction of each bundled map in ``REFERENCE_MAPS``."""
    from uavsim.app.density.suite import covered_fraction
    from uavsim.scenario import load_scenario, obstacles_array

    out = {}
    for name in REFERENCE_MAPS:
        sc = load_scenario(name)
        out[name] = covered_fraction(obstacles_array(sc), sc.arena.width, sc.arena.height)
    return out


def _by_model(rows: Sequence[dict[str, Any]]) -> dict[str, list[dict[str, Any]]]:
    models: dict[str, list[dict[str, Any]]] = {}
    for row in rows:
        models.setdefault(row["model"], []).append(row)
    for rs in models.values():
        rs.sort(key=lambda r: r["level"])
    return models


def plot_density(rows: Sequence[dict[str, Any]], out: str | os.PathLike, *, title: str = "",
                 references: dict[str, float] | None = None) -> Path:
    """A 3 x 2 PNG: the capture rate beside the tracking rate, then collision, out of bounds and
    timeout (%) against density (%), one line per model, its 95 % interval over layouts shaded
    (``density_figure``); written atomically (0644)."""
    from agents.fileio import atomic_save_figure

    fig = density_figure(rows, title=title, references=references)
    return atomic_save_figure(fig, out, format="png")


def density_figure(rows: Sequence[dict[str, Any]], *, title: str = "", references: dict[str, float] | None = None):
    """The matplotlib ``Figure`` of ``plot_density`` (the planner's line black and dashed)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10, 11), dpi=110, layout="constrained")
    grid = fig.subplots(3, 2, sharex=True)
    axes = grid.ravel()[:len(RATES)]
    grid.ravel()[-1].set_axis_off()  # five panels: the sixth place holds the legend
    models = _by_model(rows)
    agents = [m for m in models if m != PLANNER]
    for ax, rate in zip(axes, RATES):
        for model, rs in models.items():
            x = [100 * r["density"] for r in rs]
            y = [100 * r[rate]["mean"] for r in rs]
            lo = [100 * r[rate]["lo"] for r in rs]
            hi = [100 * r[rate]["hi"] for r in rs]
            if model == PLANNER:  # the upper bound: black, dashed, drawn over the agents
                ax.plot(x, y, marker="s", ms=4, lw=2.2, ls="--", color="k", label=PLANNER_LEGEND, zorder=5)
                ax.fill_between(x, lo, hi, color="k", alpha=0.08, lw=0)
                continue
            i = agents.index(model)
            color = f"C{i % 10}"
            # the colour cycle has ten; past them a line keeps its colour apart by dash and marker
            ls, marker = (("-", "o"), ("-.", "^"), (":", "s"))[(i // 10) % 3]
            ax.plot(x, y, marker=marker, ms=3.5, lw=1.5, ls=ls, color=color, label=model)
            ax.fill_between(x, lo, hi, color=color, alpha=0.15, lw=0)
        for name, d in (references or {}).items():
            ax.axvline(100 * d, color="0.5", ls=":", lw=1)
            ax.text(100 * d, 0.5, f"{name} map ", transform=ax.get_xaxis_transform(), fontsize=7, color="0.4",
                    ha="right", va="center", rotation=90)
        ax.set_ylim(-2, 102)
        ax.set_title(TITLES[rate], fontsize=10)
        ax.set_ylabel("% of episodes")
        ax.grid(True, alpha=0.3)
    for ax in axes[-2:]:
        ax.set_xlabel("obstacle density (% of the arena covered)")
        ax.xaxis.set_tick_params(labelbottom=True)
    handles, labels = axes[0].get_legend_handles_labels()
    if PLANNER_LEGEND in labels:  # the upper bound first
        k = labels.index(PLANNER_LEGEND)
        handles, labels = [handles[k]] + handles[:k] + handles[k + 1:], [labels[k]] + labels[:k] + labels[k + 1:]
    grid.ravel()[-1].legend(handles, labels, loc="center", fontsize=9, frameon=False)  # in the empty sixth place
    if title:
        fig.suptitle(title, fontsize=10)
    return fig


def _pct(v: float) -> str:
    return f"{100 * v:.0f}"


def markdown_tables(rows: Sequence[dict[str, Any]], flyers: Sequence[dict[str, Any]], meta: dict[str, Any]) -> str:
    """The capture rate and the tracking rate with their intervals per density (one column per
    model), then collision / out of bounds / timeout, then who flew with which settings and how
    the suite was built."""
    models = _by_model(rows)
    names = list(models)
    levels = models[names[0]] if names else []
    gaps = meta.get("gaps") or [None] * len(levels)
    head = ("| density | circles | median gap | " + " | ".join(names) + " |\n|---|---|---|"
            + "---|" * len(names))
    success = [head]
    tracked = [head]
    modes = [head]
    for k, level in enumerate(levels):
        cells_s, cells_t, cells_m = [], [], []
        for name in names:
            r = models[name][k]
            for cells, rate in ((cells_s, "success"), (cells_t, "tracking")):
                s = r[rate]
                cells.append(f"{_pct(s['mean'])} ({_pct(s['lo'])}-{_pct(s['hi'])})")
            cells_m.append(" / ".join(_pct(r[m]["mean"]) for m in ("collision", "out_of_bounds", "timeout")))
        gap = "-" if gaps[k] is None else f"{gaps[k]:.1f}"
        lead = f"| {100 * level['density']:.1f} % | {level['count']} | {gap} | "
        success.append(lead + " | ".join(cells_s) + " |")
        tracked.append(lead + " | ".join(cells_t) + " |")
        modes.append(lead + " | ".join(cells_m) + " |")
    layouts, episodes = meta.get("layouts"), meta.get("episodes")
    lines = [
        f"Capture rate (%, episodes that end captured) against obstacle density: mean over {layouts} layouts "
        f"per density ({episodes} episodes each) and its 95 % t-interval over layouts."
        + (" The planner column is the pursuer that knows the whole map (uavsim.planner, the same actions and "
           "limits through env.step): the upper bound, what the map allows." if PLANNER in models else ""),
        "",
        *success,
        "",
        "Tracking rate (%, 1 - collision - out of bounds: episodes that end without a failure, a timeout "
        "included) against obstacle density, the same way.",
        "",
        *tracked,
        "",
        "Median gap: the median over a level's circles of the gap to the nearest circle, surface to surface "
        "(world units; the pursuer's radius is 1, its lidar range 15).",
        "",
        "Failures (%): collision / out of bounds / timeout, mean over layouts.",
        "",
        *modes,
        "",
        "Flown with (over each map's paper defaults): "
        + "; ".join(f"{f['label']}: " + (", ".join(f"{k}={v}" for k, v in f["flown_with"].items()) or "defaults")
                    for f in flyers) + ".",
    ]
    for f in flyers:
        lines += [f"Note on {f['label']}: {n}" for n in f["notes"]]
    if PLANNER in models and len(names) > 1:
        lines += ["", *shortfall_lines(models, gaps)]
    if meta.get("reference") and len(names) > 1:
        for rate in ("success", "tracking"):
            lines += ["", *paired_lines(meta["results"], meta["reference"], rate=rate)]
    if meta.get("suite_line"):
        lines += ["", meta["suite_line"]]
    return "\n".join(lines) + "\n"


def shortfall_lines(models: dict[str, list[dict[str, Any]]], gaps: Sequence[Any]) -> list[str]:
    """Each model's capture shortfall (100 - its capture rate, mean over layouts) split into the
    map's part (100 - the planner's capture rate: episodes the pursuer that knows the map misses
    too) and the agent's (the planner's capture rate - the model's), per density."""
    plan = models[PLANNER]
    others = [m for m in models if m != PLANNER]
    lines = [f"Where the captures are lost: the map or the agent. Map: 100 - the planner's capture rate (the "
             "pursuer that knows the whole map, uavsim.planner, misses these too); each model's column: the "
             "planner's capture rate - the model's, in points (mean over layouts; negative: the model caught "
             "more). A model's shortfall, 100 - its capture rate, is the sum of the two.", "",
             "| density | circles | median gap | map | " + " | ".join(others) + " |",
             "|---|---|---|---|" + "---|" * len(others)]
    for k, level in enumerate(plan):
        cap = level["success"]["mean"]
        cells = []
        for m in others:
            row = next((r for r in models[m] if r["level"] == level["level"]), None)
            cells.append("-" if row is None else f"{100 * (cap - row['success']['mean']):+.0f}")
        gap = "-" if k >= len(gaps) or gaps[k] is None else f"{gaps[k]:.1f}"
        lines.append(f"| {100 * level['density']:.1f} % | {level['count']} | {gap} | {100 * (1 - cap):.0f} | "
                     + " | ".join(cells) + " |")
    return lines


PAIRED_RESAMPLES = 10_000
DENSE = 0.30
"""Where the suite's two halves meet in the paired table (about where every agent starts to fail)."""


def paired_comparison(results: Sequence[dict[str, Any]], reference: str, seed: int = 0,
                      rate: str = "success") -> list[dict[str, Any]]:
    """``reference`` against every other model on the same layouts: the mean over layouts of the
    difference in ``rate`` ("success": the capture rate, or "tracking"), with a 95 % percentile interval from a paired bootstrap over layouts
    (``PAIRED_RESAMPLES`` resamples from ``default_rng(seed)``), for all layouts, those up to
    ``DENSE`` covered and those above. The layouts are shared, so pairing removes the map-to-map
    variation that the per-density intervals carry."""
    import numpy as np

    by: dict[str, dict[tuple[int, int], tuple[float, float]]] = {}
    for r in results:
        by.setdefault(r["model"], {})[(r["level"], r["slot"])] = (layout_rate(r, rate), float(r["density"]))
    if reference not in by:
        raise ValueError(f"--reference {reference}: not among the benchmarked models ({', '.join(by)})")
    rng = np.random.default_rng(seed)
    out = []
    parts = (("all", lambda d: True), (f"<= {100 * DENSE:.0f} %", lambda d: d <= DENSE),
             (f"> {100 * DENSE:.0f} %", lambda d: d > DENSE))
    for part, keep in parts:
        keys = sorted(k for k, (_, d) in by[reference].items() if keep(d))
        if not keys:
            continue
        picks = rng.integers(0, len(keys), (PAIRED_RESAMPLES, len(keys)))
        a = np.array([by[reference][k][0] for k in keys])
        for model in by:
            if model == reference or any(k not in by[model] for k in keys):
                continue
            diff = a - np.array([by[model][k][0] for k in keys])
            boot = diff[picks].mean(axis=1)
            out.append({"part": part, "layouts": len(keys), "model": model, "reference_mean": float(a.mean()),
                        "model_mean": float(a.mean() - diff.mean()), "diff": float(diff.mean()),
                        "lo": float(np.percentile(boot, 2.5)), "hi": float(np.percentile(boot, 97.5)),
                        "better": int((diff > 0).sum()), "worse": int((diff < 0).sum())})
    return out


def paired_lines(results: Sequence[dict[str, Any]], reference: str, rate: str = "success") -> list[str]:
    rows = paired_comparison(results, reference, rate=rate)
    lines = [f"Paired over the same layouts: {reference} minus each model, {NAMES[rate]} in percentage points "
             f"(mean over layouts; 95 % paired bootstrap interval over layouts, {PAIRED_RESAMPLES} resamples); "
             "layouts where it did better / worse.", "",
             f"| layouts | model | {reference} | model | difference | 95 % interval | better / worse |",
             "|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['part']} ({r['layouts']}) | {r['model']} | {100 * r['reference_mean']:.1f} | "
                     f"{100 * r['model_mean']:.1f} | {100 * r['diff']:+.1f} | "
                     f"{100 * r['lo']:+.1f} to {100 * r['hi']:+.1f} | {r['better']} / {r['worse']} |")
    return lines
