"""Live validation of the map being edited: ``uavsim scenario check``'s findings, word for word.

``validate(doc, state)`` runs ``uavsim.scenario.mapcheck.check_map`` on the document as it would be
saved, the function behind ``uavsim scenario check``: the loader, the sampled resets, every circle
past a wall (errors, each with its JSON path, not just the first one the loader stops at) and every
pair of overlapping circles (warnings: the simulator accepts overlaps, but a user drawing circles
rarely means them). The circles of both kinds are marked (``Report.marked``).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from uavsim import params as P
from uavsim.scenario.mapcheck import CHECK_EPISODES, Finding, check_map, circle_findings

from . import io
from . import model as M

__all__ = ["CHECK_EPISODES", "Report", "validate"]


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


def _report(findings: list[Finding], loaded: bool) -> Report:
    errors = [str(f) for f in findings if f.severity == "error"]
    marked: dict[int, str] = {}
    for f in findings:
        if f.list_path == "obstacles":
            for i in f.circles:
                marked.setdefault(i, f.kind)
    return Report(error=errors[0] if errors and loaded else None, problems=errors,
                  warnings=[str(f) for f in findings if f.severity == "warning"], marked=marked)


def validate(doc: dict[str, Any], state: M.MapState, *, full: bool = True) -> Report:
    """The report on ``doc`` with ``state`` applied. ``full=False`` skips the loader and the
    sampled resets (tens of milliseconds) and checks the circles only: for frames of a drag."""
    if full:
        return _report(list(check_map(io.with_state(doc, state), CHECK_EPISODES).findings), loaded=True)
    arena = P.ArenaParams(width=float(state.width), height=float(state.height))
    return _report(circle_findings(state.obstacles, arena), loaded=False)
