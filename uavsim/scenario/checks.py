"""The checks a schema cannot make: cross-field ranges, obstacles inside the arena, and spawns
(fixed ones valid; a valid random spawn exists on every layout to check, by the free-space grid).
The loader runs them (``build``); a map's whole check as users see it is ``mapcheck``.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from uavsim import params as P
from uavsim.geometry import obstacles_array

from .errors import ScenarioError, num, show
from .feasibility import free_space_extremes
from .generator import draw_obstacles
from .sampling import SPAWN_TEST_DRAWS, check_spawn_sampling

PER_EPISODE_TEST_DRAWS = 3
"""Per-episode generators are checked on the layouts of ``np.random.default_rng(k)``, k < this."""


MAX_NON_OVERLAPPING = 2000
"""Most circles a generator places without overlap (the placement is sequential; its cost grows
with the square of the count)."""
REWARD_TERM_MAX = 1e6
"""Largest magnitude any one reward term may reach per step, so sums and returns stay finite."""


def check_ranges(s: P.Scenario, label: str) -> None:
    """Cross-field ranges: speeds and radii against the arena, the generator's radii, room for
    spawns, and reward constants whose terms stay finite."""
    _check_motion(s, label)
    if s.generator is not None:
        _check_generator(s.generator, s.arena, label)
    _check_spawn_room(s, label)
    _check_reward_terms(s, label)
    if s.guide is not None:
        _check_guide(s, label)


GUIDE_MAX_CELLS = 1_000_000
"""The memory guide's grid at most this many cells: its plan's graph (8 edges a cell) stays in memory."""


def _check_guide(s: P.Scenario, label: str) -> None:
    cell = s.guide.cell
    cells = math.ceil(s.arena.width / cell) * math.ceil(s.arena.height / cell)
    if cells > GUIDE_MAX_CELLS:
        least = math.sqrt(s.arena.width * s.arena.height / GUIDE_MAX_CELLS)
        raise ScenarioError(label, "guide.cell",
                            f"{show(cell)} gives the {show(s.arena.width)} x {show(s.arena.height)} arena a memory grid of "
                            f"{cells:,} cells, more than {GUIDE_MAX_CELLS:,}; raise guide.cell to at least {least:.3g}")


def _check_motion(s: P.Scenario, label: str) -> None:
    """v0 <= v_max; no step longer than half the arena; bodies no larger than the spawn clearance."""
    w, h, c = s.arena.width, s.arena.height, s.episode.spawn_clearance
    if s.pursuer.v0 > s.pursuer.v_max:
        raise ScenarioError(label, "pursuer.v0", f"must be <= pursuer.v_max ({show(s.pursuer.v_max)}), got {show(s.pursuer.v0)}")
    limits = (
        ("pursuer.v_max", s.pursuer.v_max, min(w, h) / 2, "half the arena's shorter side"),
        ("evader.vx_max", s.evader.vx_max, w / 2, "half the arena's width"),
        ("evader.vy_max", s.evader.vy_max, h / 2, "half the arena's height"),
    )
    spawn = s.evader.spawn
    if spawn is not None:  # a fixed start velocity may exceed vx_max / vy_max, not the arena
        limits += tuple(
            (f"evader.spawn.{key}", abs(value), side / 2, f"half the arena's {words}")
            for key, value, side, words in (("vx", spawn.vx, w, "width"), ("vy", spawn.vy, h, "height"))
            if value is not None
        )
    for path, value, limit, words in limits:
        if value > limit:
            raise ScenarioError(
                label, path,
                f"{show(value)} per step is more than {words} ({show(limit)}) in the {show(w)} x {show(h)} arena; "
                f"must be <= {show(limit)}",
            )
    for who in ("pursuer", "evader"):
        radius = getattr(s, who).radius
        if radius > c:
            raise ScenarioError(
                label, f"{who}.radius",
                f"{show(radius)} is more than episode.spawn_clearance ({show(c)}): a {who} spawned that close to a "
                f"wall or obstacle would overlap it; lower the radius or raise spawn_clearance",
            )


def _check_generator(gen: P.ObstacleGenerator, arena: P.ArenaParams, label: str) -> None:
    w, h = arena.width, arena.height
    if gen.radius_min > gen.radius_max:
        raise ScenarioError(
            label, "obstacle_generator.radius_min",
            f"must be <= radius_max ({show(gen.radius_max)}), got {show(gen.radius_min)}",
        )
    if gen.count_max is not None and gen.count_max < gen.count:
        raise ScenarioError(
            label, "obstacle_generator.count_max",
            f"must be >= count ({gen.count}), got {gen.count_max}",
        )
    most, key = (gen.count, "count") if gen.count_max is None else (gen.count_max, "count_max")
    if not gen.allow_overlap and most > MAX_NON_OVERLAPPING:
        raise ScenarioError(
            label, f"obstacle_generator.{key}",
            f"at most {MAX_NON_OVERLAPPING} circles are placed without overlap, got {most}; "
            f"lower {key} or set allow_overlap to true",
        )
    if 2 * gen.radius_max > min(w, h):
        raise ScenarioError(
            label, "obstacle_generator.radius_max",
            f"a circle of radius {show(gen.radius_max)} cannot fit in the {show(w)} x {show(h)} arena "
            f"(must be <= {show(min(w, h) / 2)})",
        )


def _check_spawn_room(s: P.Scenario, label: str) -> None:
    w, h, c = s.arena.width, s.arena.height, s.episode.spawn_clearance
    if 2 * c >= min(w, h):
        raise ScenarioError(
            label, "episode.spawn_clearance",
            f"{show(c)} leaves no room for a spawn in the {show(w)} x {show(h)} arena "
            f"(spawns must be at least this far from every wall; must be < {show(min(w, h) / 2)})",
        )
    random_spawns = s.pursuer.spawn is None or s.evader.spawn is None
    diagonal = math.hypot(w - 2 * c, h - 2 * c)
    if random_spawns and s.episode.min_spawn_separation > diagonal:
        raise ScenarioError(
            label, "episode.min_spawn_separation",
            f"{show(s.episode.min_spawn_separation)} is more than any two spawns can be apart "
            f"(the diagonal of the spawn area, {diagonal:.4g}, in a {show(w)} x {show(h)} arena with "
            f"spawn_clearance {show(c)})",
        )


def _check_reward_terms(s: P.Scenario, label: str) -> None:
    """The largest magnitude each term of Eq. 10-17 can reach per step, at most REWARD_TERM_MAX."""
    r = s.reward
    spawn = s.evader.spawn
    vx = max(s.evader.vx_max, abs(spawn.vx or 0.0)) if spawn is not None else s.evader.vx_max
    vy = max(s.evader.vy_max, abs(spawn.vy or 0.0)) if spawn is not None else s.evader.vy_max
    closing = s.pursuer.v_max + math.hypot(vx, vy)  # |d_last - d_now| per step
    reach = {
        "k_T": ("terminal", r.k_T, "k_T"),
        "k_D": ("distance", r.k_D * closing, "k_D * (pursuer.v_max + evader speed)"),
        "k_theta": ("angle", r.k_theta / 2, "k_theta / 2"),
        "r_clip": ("obstacle", r.r_clip, "r_clip"),
        "d_thr": ("line", r.k_line * max(1.0, s.lidar.range / r.d_thr - 1.0), "k_line * (lidar.range / d_thr - 1)"),
        "k_V": ("speed", r.k_V * r.v_c, "k_V * v_c"),
    }
    for key, (term, value, formula) in reach.items():
        if not value <= REWARD_TERM_MAX:
            raise ScenarioError(
                label, f"reward.{key}",
                f"the {term} term can reach {formula} = {value:.4g} per step; it must stay <= {show(REWARD_TERM_MAX)} "
                "so that rewards and returns stay finite",
            )


def check_obstacles_inside(obs: np.ndarray, arena: P.ArenaParams, label: str, path: str = "obstacles") -> None:
    """Every circle of ``obs`` (N, 3) fully inside the arena, else the first one outside, by wall
    (named ``PATH[i]``)."""
    if len(obs) == 0:
        return
    x, y, r = obs.T
    w, h = arena.width, arena.height
    tests = (
        (x - r < 0, "left wall (x - radius = {v} < 0)", x - r),
        (x + r > w, f"right wall (x + radius = {{v}} > width {show(w)})", x + r),
        (y - r < 0, "bottom wall (y - radius = {v} < 0)", y - r),
        (y + r > h, f"top wall (y + radius = {{v}} > height {show(h)})", y + r),
    )
    bad = np.flatnonzero(np.any([t[0] for t in tests], axis=0))
    if len(bad) == 0:
        return
    i = int(bad[0])
    for mask, text, values in tests:
        if mask[i]:
            raise ScenarioError(
                label, f"{path}[{i}]",
                f"circle (x={num(x[i])}, y={num(y[i])}, radius={num(r[i])}) extends past the "
                + text.format(v=num(values[i]))
                + f"; obstacles must lie fully inside the {show(w)} x {show(h)} arena",
            )


def draw_for_check(gen: P.ObstacleGenerator, arena: P.ArenaParams, seed: int, label: str) -> np.ndarray:
    """``draw_obstacles`` from ``default_rng(seed)``, its error relabelled with the scenario's source."""
    try:
        return draw_obstacles(gen, arena, np.random.default_rng(seed))
    except ScenarioError as exc:
        raise ScenarioError(label, "obstacle_generator", exc.problem) from None


def _layouts_to_check(s: P.Scenario, label: str):
    """Yield (layout (N, 3), words naming it, JSON path of the obstacles)."""
    gen = s.generator
    if gen is not None and gen.per_episode:
        for k in range(PER_EPISODE_TEST_DRAWS):
            layout = draw_for_check(gen, s.arena, k, label)
            yield layout, f"the per-episode test draw np.random.default_rng({k})", "obstacle_generator"
        if gen.count_max is not None:  # a family: its densest maps too
            densest = dataclasses.replace(gen, count=gen.count_max, count_max=None)
            for k in range(PER_EPISODE_TEST_DRAWS):
                layout = draw_for_check(densest, s.arena, k, label)
                yield (layout, f"the per-episode test draw of count_max ({gen.count_max}) circles from "
                       f"np.random.default_rng({k})", "obstacle_generator.count_max")
    elif s.layouts:
        for i, layout in enumerate(s.layouts):
            yield (obstacles_array(layout.obstacles), f"layout {i} ({layout.name or 'unnamed'})",
                   f"obstacle_layouts[{i}].obstacles")
    else:
        path = "obstacle_generator" if gen is not None else "obstacles"
        yield obstacles_array(s), "", path


def check_spawns(s: P.Scenario, label: str) -> None:
    """Fixed spawns valid, and a valid random spawn exists, on every layout to check."""
    fixed = {"pursuer": s.pursuer.spawn, "evader": s.evader.spawn}
    for k, (layout, draw_words, obstacles_path) in enumerate(_layouts_to_check(s, label)):
        for who, spawn in fixed.items():
            if spawn is not None:
                _check_fixed_spawn(who, (spawn.x, spawn.y), layout, draw_words, s, label)
        if fixed["pursuer"] is not None and fixed["evader"] is not None:
            _check_fixed_pair(s, label)
        else:
            _check_feasible(s, layout, draw_words, obstacles_path, label)
            seeds = range(k, k + 1) if draw_words else range(SPAWN_TEST_DRAWS)
            check_spawn_sampling(s, layout, draw_words, obstacles_path, label, seeds)


def _check_fixed_spawn(who, xy, layout, draw_words, s: P.Scenario, label: str) -> None:
    path, c = f"{who}.spawn", s.episode.spawn_clearance
    w, h = s.arena.width, s.arena.height
    x, y = xy
    at = f"({num(x)}, {num(y)})"
    if not (0 <= x <= w and 0 <= y <= h):
        raise ScenarioError(label, path, f"{at} is outside the {show(w)} x {show(h)} arena")
    walls = {"left": x, "right": w - x, "bottom": y, "top": h - y}
    wall, gap = min(walls.items(), key=lambda kv: kv[1])
    if gap < c:
        raise ScenarioError(
            label, path,
            f"{at} is {num(gap)} from the {wall} wall; spawns must be at least episode.spawn_clearance = {show(c)} from every wall",
        )
    if len(layout) == 0:
        return
    surface = np.hypot(layout[:, 0] - x, layout[:, 1] - y) - layout[:, 2]
    i = int(np.argmin(surface))
    if surface[i] >= c:
        return
    ox, oy, r = layout[i]
    where = f"obstacles[{i}]" if not draw_words else f"an obstacle of {draw_words}"
    circle = f"{where} (x={num(ox)}, y={num(oy)}, radius={num(r)})"
    if surface[i] < 0:
        raise ScenarioError(label, path, f"{at} is inside {circle}")
    raise ScenarioError(
        label, path,
        f"{at} is {num(surface[i])} from the surface of {circle}; spawns must be at least "
        f"episode.spawn_clearance = {show(c)} from every obstacle surface",
    )


def _check_fixed_pair(s: P.Scenario, label: str) -> None:
    p, e, sep = s.pursuer.spawn, s.evader.spawn, s.episode.min_spawn_separation
    d = math.hypot(p.x - e.x, p.y - e.y)
    if d < sep:
        raise ScenarioError(
            label, "evader.spawn",
            f"({num(e.x)}, {num(e.y)}) is {num(d)} from the pursuer's fixed spawn ({num(p.x)}, {num(p.y)}); must be at least episode.min_spawn_separation = {show(sep)}",
        )


def _check_feasible(s: P.Scenario, layout: np.ndarray, draw_words: str, obstacles_path: str, label: str) -> None:
    """Decide on a grid whether a valid random spawn (pair) exists; raise if not."""
    c, sep = s.episode.spawn_clearance, s.episode.min_spawn_separation
    hull = free_space_extremes(layout, s.arena, c)
    fixed = s.pursuer.spawn or s.evader.spawn
    where = f" in {draw_words}" if draw_words else ""
    rule = f"(spawns need episode.spawn_clearance = {show(c)} from every wall and obstacle surface)"
    if len(hull) == 0:
        raise ScenarioError(label, obstacles_path, f"no valid spawn exists{where}: no free point in the arena {rule}")
    if fixed is not None:
        reach = float(np.max(np.hypot(hull[:, 0] - fixed.x, hull[:, 1] - fixed.y)))
        if reach < sep:
            other = "evader" if s.pursuer.spawn is not None else "pursuer"
            raise ScenarioError(
                label, obstacles_path,
                f"no valid {other} spawn exists{where}: no free point is at least episode.min_spawn_separation = "
                f"{show(sep)} from the fixed spawn at ({num(fixed.x)}, {num(fixed.y)}) (farthest: {num(reach)}) {rule}",
            )
        return
    diff = hull[:, None, :] - hull[None, :, :]
    widest = float(np.sqrt(np.max(np.einsum("ijk,ijk->ij", diff, diff))))
    if widest < sep:
        raise ScenarioError(
            label, obstacles_path,
            f"no valid spawn pair exists{where}: no two free points are at least episode.min_spawn_separation = "
            f"{show(sep)} apart (widest: {num(widest)}) {rule}",
        )
