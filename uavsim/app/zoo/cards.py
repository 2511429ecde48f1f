"""A shipped agent's MODEL_CARD.md: how it was trained, what it reached, and its tests.

One layout for every card, whoever ships the agent (``uavsim sweep --ship``, or the paper's
reproduction in the checkout); the caller gives what differs: the title, the lines that say how
to train it again, and any section of its own (a sweep arm's figures across seeds).
``uavsim models`` reads the cards back (``catalog.read_card``), so the evaluation table's
columns are part of the format.
"""
from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any, Sequence

from agents.modelpath import aliases
from uavsim.app.evaluation.results import pct, rates_of


MILESTONES = (0.90, 0.95)
"""Training success rates (last 100 episodes) whose first episode a card gives."""


def milestones(metrics: Path, levels: Sequence[float] = MILESTONES) -> dict[float, dict | None]:
    """First episode at which the moving (last-100) training success rate reached each level."""
    found: dict[float, dict | None] = {lv: None for lv in levels}
    with metrics.open() as f:
        for row in csv.DictReader(f):
            ep, rate = int(row["episode"]), float(row["success_rate"])
            for lv in levels:
                if found[lv] is None and ep >= 100 and rate >= lv:
                    found[lv] = {"episode": ep, "total_steps": int(row["total_steps"]),
                                 "wall_time_s": float(row["wall_time"])}
    return found


def training_summary(run_dir: Path) -> dict[str, Any]:
    """A run folder's training as a card gives it, from its metrics.csv: episodes, env steps, the
    trainer's wall-clock, the final success rate and the ``milestones``."""
    metrics = run_dir / "metrics.csv"
    rows = list(csv.DictReader(metrics.open()))
    last = rows[-1] if rows else {}
    return {
        "episodes": len(rows),
        "total_steps": int(last.get("total_steps", 0) or 0),
        "wall_time_s": float(last.get("wall_time", 0) or 0),
        "final_success_rate": float(last.get("success_rate", 0) or 0),
        "milestones": {f"{int(k * 100)}%": v for k, v in milestones(metrics).items()},
    }


def shipped_as_line(folder: Path) -> str:
    """A card's line naming the agent's folder and the old names that still lead to it
    (``agents.modelpath``'s aliases.json beside it)."""
    old = [(o, why) for o, (new, why) in aliases([folder.parent]).items() if new == folder.name]
    line = f"Shipped as `{folder.name}`: `uavsim evaluate {folder.name}`, `agents.load_policy(\"{folder.name}\")`."
    for name, why in old:
        line += f" The old name `{name}` still works, deprecated" + (f" ({why})." if why else ".")
    return line


def milestone_lines(summary: dict) -> list[str]:
    """A card's "reached 90 % / 95 % training success" lines (``training_summary``)."""
    return [f"- reached {level} training success: " + (
        "not reached" if m is None else
        f"episode {m['episode']}, {m['total_steps']:,} env steps, {m['wall_time_s'] / 60:.1f} min")
        for level, m in summary["milestones"].items()]


RATES_NOTE = ("capture rate: the share of test episodes that end captured; tracking rate: 1 - collision - out of "
              "bounds, the episodes that end captured or still tracking at the time limit (the paper's own reading "
              "of success: its Sec. 5.1 ends a turn only by collision, border crossing or the time limit)")


def evaluation_lines(evals: dict, eval_seed: int, empty: str) -> list[str]:
    """A card's evaluation section: one row per test (label -> an eval file's dict), in order,
    with both rates (``RATES_NOTE``); ``empty``: the row shown when there is no test."""
    lines = [f"## Evaluation (deterministic policy; test episode i reset with seed {eval_seed} + i)", "",
             f"{RATES_NOTE[0].upper()}{RATES_NOTE[1:]}.", "",
             "| map | episodes | capture rate | tracking rate | collision | out of bounds | timeout | mean steps | mean path |",
             "|---|---|---|---|---|---|---|---|---|"]
    for label, e in evals.items():
        capture, tracking = rates_of(e)
        lines.append(f"| {label} | {e['episodes']} | {pct(capture)} | {pct(tracking)} | {pct(e['collision_rate'])} | "
                     f"{pct(e['out_of_bounds_rate'])} | {pct(e['timeout_rate'])} | {e['mean_steps']:.1f} | "
                     f"{e['mean_path_length']:.1f} |")
    if not evals:
        lines.append(f"| {empty} | | | | | | | | |")
    return lines


def model_card(title: str, about: Sequence[str], training: Sequence[str], *, summary: dict, config: dict,
               evals: dict, eval_seed: int, empty: str, shipped_as: Path | None = None,
               sections: Sequence[str] = ()) -> str:
    """The MODEL_CARD.md text: ``title`` (without the ``#``), ``about`` (what the file is and how
    to load it), the agent's folder (``shipped_as``: its name and old names), ``training`` (the
    lines before the final success rate: how it was made), then the final success rate and the
    ``milestones`` from ``summary`` (``training_summary``), the agent config of the run's
    ``config`` (config.json), ``sections`` (lines of the caller's own), and the ``evals`` table."""
    lines = [f"# {title}", "", *about, ""]
    if shipped_as is not None:
        lines += [shipped_as_line(Path(shipped_as)), ""]
    lines += ["## Training", *training,
              f"- final training success rate (last 100 episodes): {pct(summary['final_success_rate'])}"]
    lines += milestone_lines(summary)
    lines += ["", "## Agent config", "```json", json.dumps(config.get("agent_config", {}), indent=2), "```",
              *sections, ""]
    lines += evaluation_lines(evals, eval_seed, empty=empty)
    return "\n".join(lines) + "\n"
