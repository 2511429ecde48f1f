"""The density suite of ``uavsim maps benchmark``: generated maps from empty to the densest at
which every start remains feasible, several layouts per density, fixed seeds.

A layout is ``count`` non-overlapping circles, radius ~ U[radius_min, radius_max] (the paper's
maps use 8-25), in the arena of the shipped maps (300 x 300), drawn by the scenario generator
(``uavsim.scenario.draw_obstacles``, ``allow_overlap`` false) from a fixed seed and flown as an
explicit obstacle list (so a later change to the generator cannot change a saved suite). Its
density is the covered fraction, sum(pi r^2) / (width * height): exact, the circles do not overlap.

Feasible (``check_layout``): the map passes the scenario checks (``load_scenario``: a valid
spawn pair exists on the free-space grid, the env's spawn sampler finds one) and every start
is feasible: all valid spawn points (``episode.spawn_clearance`` from walls and obstacle
surfaces) lie in one connected region of the space the pursuer's disk can fly through. The
question is asked of the planning pursuer's own free space (``uavsim.planner.spawn_regions``:
half-unit cells, 8-connected, each edge kept only when its whole segment stays ``pursuer.radius``
from every surface, an exact segment-to-circle test), so a map the suite accepts is one on which
``uavsim.planner.PlannerPolicy``, the pursuer that knows the map, finds a way from every start
to every other (the grid may miss a gap less than about a cell wider than the disk, never invent
one: such a gap counts as shut). A
spawnable patch too small to hold a grid point still counts (a cell a fraction of a cell short
of the spawn clearance stands for it), so a shut pocket that only a sliver of spawns reaches is
refused too: the 66-circle draw of seed 10010 holds one at the top-left corner, whose exit
leaves 0.83 on each side of the disk. Otherwise a start could put the pursuer where it can
never reach the evader.

Seeds: layout slot j draws from seed ``layout_seed + j * attempts + a``, attempt a = 0, 1, ...
taken until the draw is feasible (at most ``attempts``); every count uses the same seeds, so
the suite is the same on every machine. A training family must not use generator seeds in
``[layout_seed, layout_seed + layouts * attempts)`` (default 10000-10049): those maps are held out.

The top of the range (``find_max_count``): counts 0, 1, 2, ... are tried in turn; the largest
count of the suite is the last one before the first count at which some slot finds no feasible
layout in its ``attempts`` draws. Levels are then ``levels`` counts evenly spread over 0..that.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any, Callable, Sequence

import numpy as np

from uavsim import params as P

RADIUS_MIN, RADIUS_MAX = 10.0, 25.0
"""Circle radii: those of the paper's simple map (10-25)."""
LAYOUT_SEED = 10_000
"""First layout seed (held out: training families must not use the suite's seeds)."""
MAX_COUNT = 400
"""Bound on the scan for the densest feasible count."""


@dataclass(frozen=True)
class SuiteSpec:
    """What the suite is built from; every field is a flag of ``uavsim maps benchmark``."""

    levels: int = 9
    layouts: int = 5
    attempts: int = 10
    radius_min: float = RADIUS_MIN
    radius_max: float = RADIUS_MAX
    width: float = 300.0
    height: float = 300.0
    layout_seed: int = LAYOUT_SEED
    max_count: int | None = None
    """Stop the scan here (None: scan to the feasibility boundary, at most ``MAX_COUNT``)."""

    def __post_init__(self) -> None:
        for name, low in (("levels", 2), ("layouts", 1), ("attempts", 1)):
            if getattr(self, name) < low:
                raise ValueError(f"--{name}: must be >= {low}, got {getattr(self, name)}")
        if not 0 < self.radius_min <= self.radius_max:
            raise ValueError(f"--radius-min/--radius-max: need 0 < min <= max, "
                             f"got {self.radius_min}, {self.radius_max}")
        if self.max_count is not None and self.max_count < 0:
            raise ValueError(f"--max-count: must be >= 0, got {self.max_count}")

    def seeds(self, slot: int) -> range:
        """The draw seeds of layout slot ``slot``, in the order tried."""
        first = self.layout_seed + slot * self.attempts
        return range(first, first + self.attempts)

    @property
    def seed_range(self) -> tuple[int, int]:
        """[first, last] of every seed the suite may use."""
        return self.layout_seed, self.layout_seed + self.layouts * self.attempts - 1


@dataclass(frozen=True)
class Layout:
    """One feasible map of the suite."""

    count: int
    slot: int
    seed: int
    """The generator seed it was drawn from."""
    tries: int
    """Draws of its slot until this feasible one (1 = the first)."""
    density: float
    obstacles: tuple[tuple[float, float, float], ...]
    rejected: tuple[str, ...] = ()
    """Why each earlier draw of its slot was refused ("packing": the circles did not fit; else the check)."""

    @property
    def name(self) -> str:
        return f"density-n{self.count:03d}-s{self.seed}"


@dataclass(frozen=True)
class Suite:
    spec: SuiteSpec
    max_count: int
    """The densest count at which every slot found a feasible layout."""
    boundary: str
    """Why ``max_count + 1`` is not in the suite (the failing slot and the reason of its last draw)."""
    levels: tuple[tuple[Layout, ...], ...] = field(default=())
    """Per level (count ascending) its layouts, one per slot."""

    def layouts(self) -> list[Layout]:
        return [layout for level in self.levels for layout in level]


# ---------------------------------------------------------------------------- geometry
def covered_fraction(obstacles: Any, width: float, height: float) -> float:
    """sum(pi r^2) / (width * height) of (N, 3) circles: the density (exact when none overlap)."""
    obs = np.asarray(obstacles, dtype=float).reshape(-1, 3)
    return float(math.fsum(math.pi * r * r for r in obs[:, 2]) / (width * height))


def nearest_gaps(obstacles: Any) -> np.ndarray:
    """Each circle's gap to its nearest neighbour, surface to surface ((N,); empty below 2 circles)."""
    obs = np.asarray(obstacles, dtype=float).reshape(-1, 3)
    if len(obs) < 2:
        return np.zeros(0)
    centres = np.hypot(obs[:, None, 0] - obs[None, :, 0], obs[:, None, 1] - obs[None, :, 1])
    gaps = centres - obs[:, None, 2] - obs[None, :, 2]
    np.fill_diagonal(gaps, np.inf)
    return gaps.min(axis=1)


def median_gap(layouts: Sequence[Layout]) -> float | None:
    """The median nearest-neighbour gap over the circles of ``layouts`` (None without two circles)."""
    gaps = np.concatenate([nearest_gaps(x.obstacles) for x in layouts] or [np.zeros(0)])
    return float(np.median(gaps)) if gaps.size else None


def start_regions(obstacles: Any, arena: P.ArenaParams, clearance: float, body: float) -> tuple[int, float]:
    """(regions holding a valid spawn, fraction of the possible spawn cells in the largest of them):
    ``uavsim.planner.spawn_regions`` for a disk of radius ``body`` and spawns ``clearance`` from
    walls and obstacle surfaces (module docstring)."""
    from uavsim.planner import spawn_regions

    return spawn_regions(np.asarray(obstacles, dtype=float).reshape(-1, 3), arena.width, arena.height, body,
                         clearance)


# ---------------------------------------------------------------------------- maps
def layout_doc(obstacles: Any, spec: SuiteSpec, count: int, seed: int) -> dict[str, Any]:
    """The scenario dict of a drawn layout (explicit obstacles; the paper's settings otherwise)."""
    obs = np.asarray(obstacles, dtype=float).reshape(-1, 3)
    density = covered_fraction(obs, spec.width, spec.height)
    return {
        "name": f"density-n{count:03d}-s{seed}",
        "description": (f"uavsim maps benchmark: {count} non-overlapping circles of radius "
                        f"{spec.radius_min:g}-{spec.radius_max:g} (obstacle_generator seed {seed}), "
                        f"{100 * density:.2f}% of the arena covered; a held-out map of the density suite."),
        "arena": {"width": spec.width, "height": spec.height},
        "obstacles": [{"x": float(x), "y": float(y), "radius": float(r)} for x, y, r in obs],
    }


def draw(spec: SuiteSpec, count: int, seed: int) -> np.ndarray:
    """The generator's circles for ``count`` and ``seed`` (``ScenarioError`` when they do not fit)."""
    from uavsim.scenario import draw_obstacles

    gen = P.ObstacleGenerator(count=count, radius_min=spec.radius_min, radius_max=spec.radius_max, seed=seed,
                              per_episode=False, allow_overlap=False)
    return draw_obstacles(gen, P.ArenaParams(spec.width, spec.height), np.random.default_rng(seed))


def check_layout(doc: dict[str, Any]) -> str | None:
    """None when the map is feasible (module docstring), else why not."""
    from uavsim.scenario import ScenarioError, load_scenario, obstacles_array

    try:
        sc = load_scenario(doc)
    except ScenarioError as exc:
        return f"scenario check: {exc.path}: {exc.problem}" if exc.path else f"scenario check: {exc.problem}"
    n, largest = start_regions(obstacles_array(sc), sc.arena, sc.episode.spawn_clearance, sc.pursuer.radius)
    if n == 0:
        return "no valid spawn point on the grid"
    if n > 1:
        return (f"the valid spawn points lie in {n} separate regions (the largest holds {100 * largest:.1f}%): "
                "a pursuer could start where it can never reach the evader")
    return None


def draw_layout(spec: SuiteSpec, count: int, slot: int) -> tuple[Layout | None, str]:
    """The first feasible draw of ``slot`` at ``count`` -> (layout, ""), or (None, the last draw's reason)."""
    from uavsim.scenario import ScenarioError

    reason, rejected = "", []
    for tries, seed in enumerate(spec.seeds(slot), start=1):
        try:
            obs = draw(spec, count, seed)
        except ScenarioError as exc:
            reason = f"seed {seed}: {exc.problem}"
            rejected.append("packing")
            continue
        problem = check_layout(layout_doc(obs, spec, count, seed))
        if problem is None:
            circles = tuple((float(x), float(y), float(r)) for x, y, r in obs)
            return Layout(count, slot, seed, tries, covered_fraction(obs, spec.width, spec.height), circles,
                          tuple(rejected)), ""
        reason = f"seed {seed}: {problem}"
        rejected.append(problem)
    return None, reason


def find_max_count(spec: SuiteSpec, on_count: Callable[[int], None] | None = None
                   ) -> tuple[int, str, dict[int, tuple[Layout, ...]]]:
    """Scan counts 0, 1, ... -> (max count, why the next fails, {count: its layouts})."""
    found: dict[int, tuple[Layout, ...]] = {}
    limit = MAX_COUNT if spec.max_count is None else spec.max_count
    for count in range(limit + 1):
        if on_count is not None:
            on_count(count)
        drawn = []
        for slot in range(spec.layouts):
            layout, reason = draw_layout(spec, count, slot)
            if layout is None:
                why = (f"at {count} circles, layout slot {slot} found no feasible map in {spec.attempts} draws "
                       f"(last: {reason})")
                if count == 0:
                    raise ValueError(f"the empty map is not feasible: {why}")
                return count - 1, why, found
            drawn.append(layout)
        found[count] = tuple(drawn)
    return limit, f"stopped at the scan limit of {limit} circles" + (" (--max-count)" if spec.max_count is not None
                                                                     else ""), found


def level_counts(max_count: int, levels: int) -> list[int]:
    """``levels`` counts evenly over 0..max_count (rounded; repeats dropped)."""
    return sorted({int(round(c)) for c in np.linspace(0, max_count, levels)})


def build_suite(spec: SuiteSpec, progress: bool = False) -> Suite:
    """The suite of ``spec``: the same on every run (fixed seeds)."""
    from tqdm import tqdm

    bar = tqdm(desc="feasible maps", unit="count", disable=not progress, dynamic_ncols=True)
    try:
        top, boundary, found = find_max_count(spec, on_count=lambda _c: bar.update(1))
    finally:
        bar.close()
    levels = tuple(found[c] for c in level_counts(top, spec.levels))
    return Suite(spec, top, boundary, levels)


def suite_summary(suite: Suite) -> dict[str, Any]:
    """The suite as JSON: spec, boundary, and per level its layouts (seed, tries, density, circles)."""
    return {
        "spec": asdict(suite.spec),
        "max_count": suite.max_count,
        "boundary": suite.boundary,
        "seed_range": list(suite.spec.seed_range),
        "levels": [
            {"count": level[0].count, "density_mean": float(np.mean([x.density for x in level])),
             "median_gap": median_gap(level),
             "layouts": [{"slot": x.slot, "seed": x.seed, "tries": x.tries, "rejected": list(x.rejected),
                          "density": x.density, "name": x.name, "obstacles": [list(c) for c in x.obstacles]}
                         for x in level]}
            for level in suite.levels
        ],
    }


def format_suite(suite: Suite) -> str:
    """What ``--list`` prints: one line per level, then the seeds and the boundary."""
    spec = suite.spec
    lines = [f"density suite: {len(suite.levels)} levels x {spec.layouts} layouts, circles of radius "
             f"{spec.radius_min:g}-{spec.radius_max:g} in a {spec.width:g} x {spec.height:g} arena"]
    for k, level in enumerate(suite.levels):
        dens = [x.density for x in level]
        seeds = " ".join(f"{x.seed}" + (f"({x.tries})" if x.tries > 1 else "") for x in level)
        refused = [why for x in level for why in x.rejected]
        packing = refused.count("packing")
        why = f"; refused draws: {packing} did not fit, {len(refused) - packing} failed the check" if refused else ""
        lines.append(f"  level {k}: {level[0].count:3d} circles, density {100 * np.mean(dens):5.1f}% "
                     f"({100 * min(dens):.1f}-{100 * max(dens):.1f}), seeds {seeds}{why}")
    lo, hi = spec.seed_range
    lines.append(f"densest feasible: {suite.max_count} circles; {suite.boundary}")
    lines.append(f"layout seeds {lo}-{hi} (held out: training families must not use them); "
                 "(k) = the k-th draw of that slot was the first feasible one")
    return "\n".join(lines)
