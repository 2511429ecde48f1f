"""Pictures made with matplotlib: training curves (the paper's Figs. 6, 7) and scenario previews.

matplotlib is imported inside the functions, and only its object API (``Figure`` rendered by
the Agg canvas) is used: no pyplot, no global backend switch, no display needed.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import NamedTuple

import numpy as np

from agents.fileio import atomic_save_figure
from agents.metrics import MetricsError, read_metrics, trailing_mean
from uavsim.params import Scenario


# ---------------------------------------------------------------------------- training curves
def run_label(run_dir: str | Path) -> str:
    """``MPTD3 · simple · noise`` from config.json (algo, scenario, noise), else the dir name."""
    run_dir = Path(run_dir)
    try:
        from agents.fileio import parse_user_json, read_user_text

        config = parse_user_json(read_user_text(run_dir / "config.json"), run_dir / "config.json")
    except (OSError, ValueError):  # missing, a FIFO, not JSON, nested too deep: no label from it
        return run_dir.resolve().name
    if not isinstance(config, dict) or not config.get("algo"):
        return run_dir.resolve().name
    parts = [str(config["algo"]).upper()]
    scenario = config.get("scenario")
    if isinstance(scenario, str) and scenario:
        parts.append(Path(scenario).stem if scenario.endswith(".json") else scenario)
    elif isinstance(scenario, dict) and scenario.get("name"):
        parts.append(str(scenario["name"]))
    if _config_noise(config):
        parts.append("noise")
    return " · ".join(parts)


def _config_noise(config: dict) -> bool:
    for holder in (config, config.get("overrides"), config.get("env"), config.get("env_kwargs")):
        if isinstance(holder, dict) and isinstance(holder.get("noise"), bool):
            return holder["noise"]
    return False


class EvalSeries(NamedTuple):
    episodes: np.ndarray
    capture: np.ndarray
    """Capture rate (evaluations.csv ``success_rate``), %."""
    per_evaluation: int
    """Test episodes per evaluation (the last row's)."""
    tracking: np.ndarray | None
    """Tracking rate, % (NaN for rows written before the column existed); None when no row has one."""


def eval_series(run_dir: str | Path) -> EvalSeries | None:
    """A run's evaluations.csv (written by ``uavsim train --eval-every``) as percentages against
    episode; None when it has none. A file from before ``tracking_rate`` existed has no tracking series."""
    from agents.evalcb import EVALUATIONS_FILE, read_evaluations

    rows = read_evaluations(Path(run_dir) / EVALUATIONS_FILE)
    if not rows:
        return None
    tracking = np.array([np.nan if r.tracking_rate is None else 100.0 * r.tracking_rate for r in rows])
    return EvalSeries(np.array([r.episode for r in rows]), np.array([100.0 * r.success_rate for r in rows]),
                      rows[-1].episodes, None if np.isnan(tracking).all() else tracking)


def plot_curves(run_dirs: list[str | Path], out: str | Path, window: int = 50) -> Path:
    """Cumulative reward, steps per episode and success rate against episode, runs overlaid.

    Each panel shows the raw per-episode values faintly and their ``window``-episode trailing
    mean on top (the success-rate panel's raw values are the logged last-100-episode rate); a run
    with evaluations during training adds their capture rate, dashed, and their tracking rate
    (dotted; not in files written before that column existed) to the success panel.
    """
    if not run_dirs:
        raise MetricsError("no run directories given")
    if window < 1:
        raise ValueError(f"--window must be >= 1, got {window}")
    runs = [(Path(d), read_metrics(d)) for d in run_dirs]
    labels = [run_label(d) for d, _ in runs]
    counts = {lab: labels.count(lab) for lab in labels}
    for i, lab in enumerate(labels):  # two runs with the same config: tell them apart
        if counts[lab] > 1:
            labels[i] = f"{lab} ({runs[i][0].resolve().name})"

    from matplotlib.figure import Figure

    fig = Figure(figsize=(15, 4.4), dpi=110, layout="constrained")
    axes = fig.subplots(1, 3)
    panels = (
        ("return", "(a) cumulative reward per episode", "episode return", 1.0),
        ("steps", "(b) steps per episode", "steps", 1.0),
        ("success_rate", "(c) training success rate", "success rate, last 100 episodes (%)", 100.0),
    )
    for k, ((run_dir, m), label) in enumerate(zip(runs, labels)):
        colour = f"C{k % 10}"
        ep = m["episode"]
        for ax, (col, _, _, scale) in zip(axes, panels):
            raw = m[col] * scale
            ax.plot(ep, raw, color=colour, alpha=0.22, lw=0.8)
            ax.plot(ep, trailing_mean(raw, window), color=colour, lw=2.0,
                    marker="o" if len(ep) <= 30 else None, ms=3,  # a short run stays visible
                    label=f"{label}  (n={len(ep)})" if ax is axes[0] else None)
        evals = eval_series(run_dir)
        if evals is not None:  # uavsim train --eval-every: the deterministic test curve beside the training one
            axes[2].plot(evals.episodes, evals.capture, color=colour, lw=1.4, ls="--", marker="s", ms=3,
                         label=f"{label}: evaluation, capture rate ({evals.per_evaluation} episodes each)")
            if evals.tracking is not None:
                axes[2].plot(evals.episodes, evals.tracking, color=colour, lw=1.2, ls=":", marker="^", ms=3,
                             label=f"{label}: evaluation, tracking rate")
    evaluated = any(eval_series(d) is not None for d, _ in runs)
    if evaluated:
        axes[2].legend(loc="lower right", fontsize=8, framealpha=0.9)
        panels = (*panels[:2], (panels[2][0], "(c) success rate: training (solid), evaluation (dashed)",
                                "success rate (%)", 100.0))
    for ax, (_, title, ylabel, _) in zip(axes, panels):
        ax.set_title(title)
        ax.set_xlabel("episode")
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
    axes[2].set_ylim(-2, 102)
    axes[0].legend(loc="lower right", fontsize=9, framealpha=0.9)
    fig.suptitle(f"Training curves (bold: {window}-episode moving average; faint: per episode)",
                 fontsize=11)
    return atomic_save_figure(fig, out)


# ---------------------------------------------------------------------------- scenario preview
def preview_scenario(
    scenario: Scenario,
    out: str | Path,
    size: int = 900,
    obstacles: np.ndarray | None = None,
    note: str | None = None,
) -> Path:
    """The map as a picture: arena in world units, obstacles, the no-spawn zone, fixed spawns,
    and the lidar range and capture radius drawn to scale beside the map.

    ``obstacles`` (N, 3) overrides the scenario's own (used for one sample layout of a
    per-episode generator); ``note`` is added to the title.
    """
    from matplotlib.figure import Figure

    if size < 200:
        raise ValueError(f"--size must be at least 200 pixels, got {size}")
    if obstacles is None:
        obstacles = np.array([(o.x, o.y, o.radius) for o in scenario.obstacles], dtype=float)
    obstacles = np.asarray(obstacles, dtype=float).reshape(-1, 3)
    w, h = scenario.arena.width, scenario.arena.height

    dpi = 100
    fig_w = size / dpi
    left, right_panel, top, bottom = 0.7, 2.6, 0.55, 0.55  # inches
    ax_w = fig_w - left - right_panel - 0.15
    if ax_w < 1.0:
        raise ValueError(f"--size {size} is too small for the preview")
    ax_h = ax_w * h / w
    fig_h = ax_h + top + bottom
    fig = Figure(figsize=(fig_w, fig_h), dpi=dpi)
    ax = fig.add_axes((left / fig_w, bottom / fig_h, ax_w / fig_w, ax_h / fig_h))
    ax.set_xlim(0, w)
    ax.set_ylim(0, h)
    ax.set_aspect("equal")
    ax.set_facecolor("#f8f8f4")
    ax.set_xlabel("x (world units)")
    ax.set_ylabel("y (world units)")

    handles = _draw_obstacles(ax, scenario, obstacles) + _draw_spawns(ax, scenario)
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=9,
              frameon=False, borderaxespad=0)
    _draw_scale_panel(fig, ax, scenario, (left + ax_w + 0.02 * ax_w) / fig_w,
                      (bottom + 2 * scenario.lidar.range * ax_h / h + 0.12) / fig_h)
    ax.set_title(_preview_title(scenario, len(obstacles), note), fontsize=11)
    return atomic_save_figure(fig, out, dpi=dpi)


_ZONE = "#e9d6cc"
_LIDAR_FACE, _LIDAR_EDGE = (0, 0.78, 0.9, 0.3), (0, 0.6, 0.78)


def _draw_obstacles(ax, scenario: Scenario, obstacles: np.ndarray) -> list:
    """Obstacles and the no-spawn zone around them and along the walls; their legend handles."""
    from matplotlib.collections import PatchCollection
    from matplotlib.patches import Circle, Patch, Rectangle

    w, h = scenario.arena.width, scenario.arena.height
    clear = scenario.episode.spawn_clearance
    for rect in ((0, 0, w, clear), (0, h - clear, w, clear), (0, 0, clear, h), (w - clear, 0, clear, h)):
        ax.add_patch(Rectangle(rect[:2], rect[2], rect[3], facecolor=_ZONE, edgecolor="none", zorder=1))
    # collections, not one patch each: a 1000-obstacle map draws in a fraction of a second
    ax.add_collection(PatchCollection([Circle((x, y), r + clear) for x, y, r in obstacles],
                                      facecolor=_ZONE, edgecolor="none", zorder=1))
    ax.add_collection(PatchCollection([Circle((x, y), r) for x, y, r in obstacles],
                                      facecolor="#56a852", edgecolor="#286e2d", lw=0.8, zorder=2))
    return [
        Patch(facecolor="#56a852", edgecolor="#286e2d", label=f"obstacle ({len(obstacles)})"),
        Patch(facecolor=_ZONE, label=f"no spawn: within {clear:g} of\nan obstacle or a wall"),
    ]


def _draw_spawns(ax, scenario: Scenario) -> list:
    """Fixed spawns (with the pursuer's lidar disk and the separation ring); their legend handles."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Circle

    ep = scenario.episode
    marker_len = 0.045 * max(scenario.arena.width, scenario.arena.height)
    p_spawn, e_spawn = scenario.pursuer.spawn, scenario.evader.spawn
    handles = []
    if p_spawn is not None:
        ax.add_patch(Circle((p_spawn.x, p_spawn.y), scenario.lidar.range, facecolor=_LIDAR_FACE,
                            edgecolor=_LIDAR_EDGE, lw=0.8, zorder=3))
        ax.plot([p_spawn.x], [p_spawn.y], "o", color="#1e5ad7", ms=7, mec="k", zorder=5)
        if p_spawn.heading is not None:
            _arrow(ax, p_spawn.x, p_spawn.y, p_spawn.heading, marker_len, "#1e5ad7")
        handles.append(Line2D([], [], marker="o", ls="none", color="#1e5ad7", mec="k",
                              label="pursuer spawn (fixed)" + ("" if p_spawn.heading is not None
                                                               else ",\nrandom heading")))
    if e_spawn is not None:
        ax.plot([e_spawn.x], [e_spawn.y], "o", color="#d72828", ms=7, mec="k", zorder=5)
        if e_spawn.vx is not None and e_spawn.vy is not None and (e_spawn.vx or e_spawn.vy):
            _arrow(ax, e_spawn.x, e_spawn.y, math.atan2(e_spawn.vy, e_spawn.vx), marker_len, "#d72828")
        handles.append(Line2D([], [], marker="o", ls="none", color="#d72828", mec="k",
                              label="evader spawn (fixed)"))
    fixed = p_spawn or e_spawn
    if (p_spawn is None) != (e_spawn is None):  # the random one keeps its distance from the fixed one
        ax.add_patch(Circle((fixed.x, fixed.y), ep.min_spawn_separation, fill=False, ls="--",
                            edgecolor="0.35", lw=1.0, zorder=4))
        handles.append(Line2D([], [], ls="--", color="0.35",
                              label=f"min. spawn separation {ep.min_spawn_separation:g}"))
    return handles


def _draw_scale_panel(fig, ax, scenario: Scenario, text_x: float, text_y: float) -> None:
    """The lidar disk and the capture radius to the map's scale, beside it, with the key numbers."""
    from matplotlib.patches import Circle
    from mpl_toolkits.axes_grid1.anchored_artists import AnchoredAuxTransformBox

    ep, lidar_range = scenario.episode, scenario.lidar.range
    box = AnchoredAuxTransformBox(ax.transData, loc="lower left", bbox_to_anchor=(1.02, 0.0),
                                  bbox_transform=ax.transAxes, frameon=False, borderpad=0)
    box.drawing_area.add_artist(Circle((0, 0), lidar_range, facecolor=_LIDAR_FACE, edgecolor=_LIDAR_EDGE, lw=0.8))
    box.drawing_area.add_artist(Circle((0, 0), ep.capture_radius, fill=False, edgecolor="#d72828", lw=1.0))
    box.drawing_area.add_artist(Circle((0, 0), max(scenario.pursuer.radius, 0.4), color="#1e5ad7"))
    ax.add_artist(box)
    fig.text(text_x, text_y,
             f"arena {scenario.arena.width:g} × {scenario.arena.height:g}\n"
             f"{scenario.lidar.n_rays} lidar rays, fov {scenario.lidar.fov_deg:g}°\n"
             f"min. spawn separation {ep.min_spawn_separation:g}\n\n"
             f"to scale:\ncyan: lidar range {lidar_range:g}\nred ring: capture radius {ep.capture_radius:g}",
             fontsize=9, va="bottom")


def _preview_title(scenario: Scenario, n_obstacles: int, note: str | None) -> str:
    gen = scenario.generator
    if scenario.layouts:
        kind = f"one of a family of {len(scenario.layouts)} maps"
    elif gen is None:
        kind = "fixed"
    elif gen.per_episode:
        kind = "generated per episode"
    else:
        kind = f"generated, seed {gen.seed}"
    title = f"{scenario.name}: {n_obstacles} obstacles ({kind})"
    return title + (f"\n{note}" if note else "")


def _arrow(ax, x, y, angle, length, colour):
    ax.annotate("", xy=(x + length * math.cos(angle), y + length * math.sin(angle)), xytext=(x, y),
                arrowprops=dict(arrowstyle="-|>", color=colour, lw=1.5), zorder=6)
