"""Live validation of the map being edited, in ``uavsim scenario check``'s words.

``validate(doc, state)`` runs what ``uavsim scenario check`` runs (``load_scenario`` on the
document as it would be saved, then the sampled resets) and reports its message as that command
prints it after the file name: ``obstacles[20]: circle (x=295, y=10, radius=20) extends past the
right wall ...``. Besides, every circle that leaves the arena or overlaps another is named with
its JSON path and marked (``Report.marked``), not just the first one the loader stops at.
Overlaps do not make a map invalid (the simulator accepts them): they are warnings, shown because
a user drawing circles rarely means them.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from uavsim import params as P
from uavsim.scenario import ScenarioError, load_scenario
from uavsim.scenario.checks import check_obstacles_inside
from uavsim.scenario.errors import num

from . import io
from . import model as M

CHECK_EPISODES = 200
"""Resets sampled, as ``uavsim scenario check`` samples by default."""


@dataclass
class Report:
    """What is wrong with the map now."""

    error: str | None = None
    """``scenario check``'s message ("path: problem"), None when the check passes."""
    problems: list[str] = field(default_factory=list)
    """What makes the map invalid: the check's message first, then each other circle outside the arena."""
    warnings: list[str] = field(default_factory=list)
    """Overlapping circles (the simulator accepts them)."""
    marked: dict[int, str] = field(default_factory=dict)
    """Circle index -> why it is marked red ("outside", "overlap")."""

    @property
    def ok(self) -> bool:
        """Whether ``uavsim scenario check`` would pass the map."""
        return self.error is None


def scenario_check(doc: dict[str, Any], episodes: int = CHECK_EPISODES) -> str | None:
    """``uavsim scenario check``'s verdict on ``doc``: None, or its message without the file name."""
    from uavsim.app.scenario_cmd import _sample  # the command's own sampling and wording

    try:
        _sample(load_scenario(doc), episodes)
    except ScenarioError as exc:
        return ": ".join(part for part in (exc.path, exc.problem) if part)
    return None


def circle_problems(state: M.MapState) -> tuple[list[str], list[str], dict[int, str]]:
    """-> (each circle outside the arena, in the loader's words with that circle's index; each
    overlapping pair, named by JSON path; index -> "outside" or "overlap")."""
    outside: list[str] = []
    overlapping: list[str] = []
    marked: dict[int, str] = {}
    arena = P.ArenaParams(width=float(state.width), height=float(state.height))
    for i in M.outside(state):
        try:
            check_obstacles_inside(np.array([state.obstacles[i]], dtype=float), arena, "")
        except ScenarioError as exc:
            outside.append(f"obstacles[{i}]: {exc.problem}")
        marked[i] = "outside"
    for i, j, depth in M.overlaps(state):
        (xi, yi, ri), (xj, yj, rj) = (map(float, state.obstacles[k]) for k in (i, j))
        overlapping.append(
            f"obstacles[{j}]: circle (x={num(xj)}, y={num(yj)}, radius={num(rj)}) overlaps obstacles[{i}] "
            f"(x={num(xi)}, y={num(yi)}, radius={num(ri)}) by {num(depth)}"
        )
        marked.setdefault(i, "overlap")
        marked.setdefault(j, "overlap")
    return outside, overlapping, marked


def validate(doc: dict[str, Any], state: M.MapState, *, full: bool = True) -> Report:
    """The report on ``doc`` with ``state`` applied. ``full=False`` skips the loader and the
    sampled resets (tens of milliseconds) and checks the circles only: for frames of a drag."""
    outside, overlapping, marked = circle_problems(state)
    error = scenario_check(io.with_state(doc, state)) if full else None
    problems = ([error] if error else []) + [m for m in outside if m != error]
    return Report(error=error, problems=problems, warnings=overlapping, marked=marked)
