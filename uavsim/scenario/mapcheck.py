"""A map's whole check as users see it, the one ``uavsim scenario check`` and the map editor both
report: the loader's error, the sampled resets (``sample_resets``), every circle past a wall and,
as warnings, every pair of overlapping circles (``circle_findings``). Above the loader (it loads
the map), where ``checks`` is below it (the loader runs those).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from uavsim import params as P

from .checks import check_obstacles_inside
from .errors import ScenarioError, num
from .generator import varies_per_episode
from .loading import load_scenario
from .reading import read_source
from .sampling import TrialReport, trial_episodes

CHECK_EPISODES = 200
"""Resets sampled by default by ``check_map`` (``uavsim scenario check`` and the editor)."""
OVERLAP_TOLERANCE = 1e-9
"""Circles whose radii overlap by no more than this only touch: no warning."""
_OVERLAP_BLOCK = 512
"""Rows of the pairwise-distance block in ``circle_findings`` (memory stays O(512 * N))."""


@dataclass(frozen=True)
class Finding:
    """One thing a map check says. ``str(finding)`` is ``"path: problem"``, the words both
    ``uavsim scenario check`` and the editor show."""

    severity: str
    """"error": the map cannot be used (a run would stop on it); "warning": it can, but a hand-drawn
    map rarely means it (overlapping circles)."""
    path: str
    """JSON path, e.g. ``obstacles[12]`` ("" for a file-level problem)."""
    problem: str
    kind: str = ""
    """"outside" (a circle past a wall), "overlap" (two circles), "" (any other check)."""
    circles: tuple[int, ...] = ()
    """Indices, in the list at ``list_path``, of the circles it is about."""
    list_path: str = ""
    """JSON path of that list of circles (``obstacles`` or ``obstacle_layouts[k].obstacles``)."""

    def __str__(self) -> str:
        return ": ".join(part for part in (self.path, self.problem) if part)


@dataclass(frozen=True)
class MapCheck:
    """``check_map``'s result: every finding (errors first, the loader's own one first of all)."""

    findings: tuple[Finding, ...]
    scenario: P.Scenario | None = None
    """The loaded scenario, None when it did not load."""
    trials: TrialReport | None = None
    """The sampled resets, None when none were sampled (``sample_resets``)."""

    @property
    def errors(self) -> list[Finding]:
        return [f for f in self.findings if f.severity == "error"]

    @property
    def warnings(self) -> list[Finding]:
        return [f for f in self.findings if f.severity == "warning"]

    @property
    def ok(self) -> bool:
        """No error (warnings allowed): the map loads and its sampled resets succeed."""
        return not self.errors


def sample_resets(scenario: P.Scenario, episodes: int = CHECK_EPISODES) -> TrialReport | None:
    """Draw ``episodes`` resets' layouts and spawns as the env does (``sampling.trial_episodes``)
    when anything is random (a per-episode layout or a random spawn); None when nothing is, or
    ``episodes`` is 0. Any failure raises ``ScenarioError``: a training run stops at its first
    failed reset."""
    random_spawns = scenario.pursuer.spawn is None or scenario.evader.spawn is None
    if episodes == 0 or not (varies_per_episode(scenario) or random_spawns):
        return None
    report = trial_episodes(scenario, episodes)
    if report.failures:
        raise ScenarioError(
            "", report.path,
            f"{report.failures} of {report.episodes} sampled episodes failed (estimated failure rate "
            f"{100 * report.rate:.3g}%; a training run stops at its first failed reset); first: {report.problem}",
        )
    return report


def circle_findings(obstacles, arena: P.ArenaParams, path: str = "obstacles") -> list[Finding]:
    """Every circle of ``obstacles`` ((N, 3) x, y, radius) past a wall (an error, in the loader's
    words), then every overlapping pair (a warning: the simulator takes the union of the circles as
    the obstacle, so an overlap is allowed, but it is rarely meant in a map drawn by hand)."""
    obs = np.asarray(obstacles, dtype=float).reshape(-1, 3)
    found: list[Finding] = []
    x, y, r = obs.T
    outside = (x - r < 0) | (x + r > arena.width) | (y - r < 0) | (y + r > arena.height)
    for i in np.flatnonzero(outside).tolist():  # each in the loader's own words
        try:
            check_obstacles_inside(obs[i:i + 1], arena, "", path)
        except ScenarioError as exc:
            found.append(Finding("error", f"{path}[{i}]", exc.problem, "outside", (i,), path))
    for start in range(0, len(obs), _OVERLAP_BLOCK):  # pairs (i, j), i < j, by blocks of j
        j = np.arange(start, min(start + _OVERLAP_BLOCK, len(obs)))
        depth = r[j, None] + r[None, :] - np.hypot(x[j, None] - x[None, :], y[j, None] - y[None, :])
        depth[np.arange(len(obs))[None, :] >= j[:, None]] = 0.0
        for jj, i in zip(*np.nonzero(depth > OVERLAP_TOLERANCE)):
            a, b = int(i), int(j[jj])
            found.append(Finding(
                "warning", f"{path}[{b}]",
                f"circle (x={num(x[b])}, y={num(y[b])}, radius={num(r[b])}) overlaps {path}[{a}] "
                f"(x={num(x[a])}, y={num(y[a])}, radius={num(r[a])}) by {num(depth[jj, i])}",
                "overlap", (a, b), path,
            ))
    return found


def check_map(source, episodes: int = CHECK_EPISODES) -> MapCheck:
    """Everything ``uavsim scenario check`` and the map editor say about one map (a file, a
    bundled name or a document dict), so both say the same words with the same severity.

    Errors: the loader's verdict (``load_scenario``, which stops at its first problem), then the
    sampled resets' (``sample_resets``), then each further circle the file lists past a wall.
    Warnings: each pair of overlapping circles the file lists (``obstacles``, or each layout of
    ``obstacle_layouts``). Circles a generator draws are not checked for overlap: with
    ``allow_overlap`` true they overlap on purpose (the bundled generated-1000 does), and with it
    false they cannot.
    """
    findings: list[Finding] = []
    scenario = trials = None
    try:
        scenario = load_scenario(source)
        trials = sample_resets(scenario, episodes)
    except ScenarioError as exc:
        findings.append(Finding("error", exc.path, exc.problem))
    try:
        doc = read_source(source)[0]
    except ScenarioError:  # unreadable: the loader's error says so
        doc = {}
    if not isinstance(doc, dict):  # a list or a number: the loader's error says "must be an object"
        doc = {}
    arena = scenario.arena if scenario is not None else _arena_of(doc)
    for listed, circles in _listed_circles(doc):
        for found in circle_findings(circles, arena, listed):
            same = [k for k, f in enumerate(findings) if str(f) == str(found)]
            if same:  # the loader's own error about this circle: keep its place, name the circle
                findings[same[0]] = found
            else:
                findings.append(found)
    findings.sort(key=lambda f: f.severity != "error")  # stable: errors first, each in its order
    return MapCheck(tuple(findings), scenario, trials)


def _arena_of(doc: dict) -> P.ArenaParams:
    """The document's arena where it is two finite positive numbers, else the default's sides."""
    arena = doc.get("arena") if isinstance(doc.get("arena"), dict) else {}
    sides = {}
    for key in ("width", "height"):
        value = arena.get(key, getattr(P.ArenaParams, key))
        ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value) and value > 0
        sides[key] = float(value) if ok else float(getattr(P.ArenaParams, key))
    return P.ArenaParams(**sides)


def _circles(items) -> np.ndarray | None:
    """A JSON list of ``{"x", "y", "radius"}`` as (N, 3), or None when any entry is not one."""
    if not isinstance(items, list):
        return None
    rows = []
    for item in items:
        if not isinstance(item, dict):
            return None
        row = [item.get(k) for k in ("x", "y", "radius")]
        if not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in row):
            return None
        rows.append(row)
    return np.array(rows, dtype=float).reshape(-1, 3)


def _listed_circles(doc: dict):
    """Yield (JSON path, (N, 3)) for each list of circles the document spells out."""
    circles = _circles(doc.get("obstacles"))
    if circles is not None:
        yield "obstacles", circles
    layouts = doc.get("obstacle_layouts")
    for k, layout in enumerate(layouts if isinstance(layouts, list) else []):
        circles = _circles(layout.get("obstacles")) if isinstance(layout, dict) else None
        if circles is not None:
            yield f"obstacle_layouts[{k}].obstacles", circles
