"""The map being edited, as plain values, and the operations on it (no pygame, no files).

A ``MapState`` is immutable: every operation returns a new one, so undo and redo are a list of
states (``History``). Coordinates are world units (x right, y up, origin at the arena's lower-left
corner), as in the scenario file. Numbers a user never touched keep their Python type (``80``
stays an int, ``80.0`` a float), so saving an unedited map writes the same text back; numbers the
editor makes are snapped to the grid step ``snap`` and written as ints when whole.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Iterable

Circle = tuple  # (x, y, radius), numbers as in the file
MAX_COORD = 1_000_000.0
"""The schema's bound on every coordinate and radius (``uavsim/schemas/scenario.schema.json``)."""
MIN_ARENA = 10.0
"""The smallest arena side the editor sets (the checks say whether spawns still fit)."""
ARENA_STEP = 10.0
"""How much one arena key press changes the width or height."""


@dataclass(frozen=True)
class MapState:
    """What the editor changes: the arena's size and the circles, in file order."""

    width: float = 300
    height: float = 300
    obstacles: tuple = ()

    def circle(self, i: int) -> Circle:
        return self.obstacles[i]


def tidy(value: float, step: float = 0.0):
    """``value`` snapped to a multiple of ``step`` (0: not snapped, 6 decimals kept), as an int
    when whole: 80.0 -> 80, 80.30000000000001 -> 80.3."""
    v = float(value)
    if step > 0:
        v = float(round(v / step) * step)
    v = round(v, 6)
    if v == 0:
        return 0  # never -0
    return int(v) if v.is_integer() and abs(v) < 2 ** 53 else v


def _coord(value: float, step: float):
    return tidy(min(MAX_COORD, max(-MAX_COORD, float(value))), step)


def min_radius(step: float) -> float:
    """The smallest radius the editor makes: one snap step, at least 0.5."""
    return max(0.5, float(step))


def _radius(value: float, step: float):
    r = tidy(min(MAX_COORD, max(min_radius(step), float(value))), step)
    return r if r > 0 else tidy(min_radius(step))


# ---------------------------------------------------------------------------- operations
def add_circle(state: MapState, x: float, y: float, radius: float, step: float = 1.0) -> MapState:
    """A new circle at the end of the list (it becomes ``obstacles[len - 1]``)."""
    circle = (_coord(x, step), _coord(y, step), _radius(radius, step))
    return replace(state, obstacles=state.obstacles + (circle,))


def move_circle(state: MapState, i: int, x: float, y: float, step: float = 1.0) -> MapState:
    """Circle ``i``'s centre to (x, y); its radius untouched."""
    _x, _y, r = state.obstacles[i]
    return _set(state, i, (_coord(x, step), _coord(y, step), r))


def resize_circle(state: MapState, i: int, radius: float, step: float = 1.0) -> MapState:
    """Circle ``i``'s radius (at least ``min_radius(step)``); its centre untouched."""
    x, y, _r = state.obstacles[i]
    return _set(state, i, (x, y, _radius(radius, step)))


def delete_circle(state: MapState, i: int) -> MapState:
    """Remove circle ``i``; the ones after it move up one index."""
    return replace(state, obstacles=state.obstacles[:i] + state.obstacles[i + 1:])


def set_arena(state: MapState, width: float, height: float) -> MapState:
    """The arena's size, each side between ``MIN_ARENA`` and the schema's bound."""
    w = tidy(min(MAX_COORD, max(MIN_ARENA, float(width))))
    h = tidy(min(MAX_COORD, max(MIN_ARENA, float(height))))
    same_w = float(w) == float(state.width)
    same_h = float(h) == float(state.height)
    return replace(state, width=state.width if same_w else w, height=state.height if same_h else h)


def _set(state: MapState, i: int, circle: Circle) -> MapState:
    if tuple(map(float, circle)) == tuple(map(float, state.obstacles[i])):
        return state  # nothing changed: keep the file's numbers as they were
    return replace(state, obstacles=state.obstacles[:i] + (circle,) + state.obstacles[i + 1:])


def same(a: MapState, b: MapState) -> bool:
    """Whether two states describe the same map (80 and 80.0 are equal)."""
    return (float(a.width), float(a.height)) == (float(b.width), float(b.height)) and len(a.obstacles) == len(
        b.obstacles) and all(tuple(map(float, p)) == tuple(map(float, q)) for p, q in zip(a.obstacles, b.obstacles))


# ---------------------------------------------------------------------------- picking
def hit_test(state: MapState, x: float, y: float, tolerance: float) -> tuple[int, str] | None:
    """Which circle is under (x, y): ``(index, "rim")`` within ``tolerance`` of its edge (a
    drag there resizes), ``(index, "body")`` inside it (a drag there moves), None for neither.
    The last circle drawn (the highest index) is on top and wins."""
    for i in range(len(state.obstacles) - 1, -1, -1):
        cx, cy, r = map(float, state.obstacles[i])
        d = math.hypot(x - cx, y - cy)
        inner = min(tolerance, r / 2)
        if r - inner <= d <= r + tolerance:
            return i, "rim"
        if d < r:
            return i, "body"
    return None


# ---------------------------------------------------------------------------- geometry checks
def overlaps(state: MapState) -> list[tuple[int, int, float]]:
    """Pairs of circles that overlap, ``(i, j, depth)`` with i < j and depth = r_i + r_j - d > 0
    (circles that only touch do not overlap)."""
    out = []
    obs = [tuple(map(float, c)) for c in state.obstacles]
    for j, (xj, yj, rj) in enumerate(obs):
        for i in range(j):
            xi, yi, ri = obs[i]
            depth = ri + rj - math.hypot(xi - xj, yi - yj)
            if depth > 1e-9:
                out.append((i, j, depth))
    return out


def outside(state: MapState) -> list[int]:
    """Indices of the circles that do not lie fully inside the arena."""
    w, h = float(state.width), float(state.height)
    out = []
    for i, c in enumerate(state.obstacles):
        x, y, r = map(float, c)
        if x - r < 0 or x + r > w or y - r < 0 or y + r > h:
            out.append(i)
    return out


# ---------------------------------------------------------------------------- undo / redo
class History:
    """Undo and redo over committed states: ``push`` a new state (it drops what could be redone),
    ``undo`` / ``redo`` step back and forth; ``current`` is the state shown."""

    def __init__(self, state: MapState, limit: int = 1000) -> None:
        self._states = [state]
        self._at = 0
        self.limit = limit

    @property
    def current(self) -> MapState:
        return self._states[self._at]

    def push(self, state: MapState) -> bool:
        """Commit ``state`` (nothing happens when it equals the current one); True if pushed."""
        if same(state, self.current):
            return False
        del self._states[self._at + 1:]
        self._states.append(state)
        if len(self._states) > self.limit:
            del self._states[0]
        self._at = len(self._states) - 1
        return True

    def undo(self) -> bool:
        if self._at == 0:
            return False
        self._at -= 1
        return True

    def redo(self) -> bool:
        if self._at == len(self._states) - 1:
            return False
        self._at += 1
        return True

    @property
    def can_undo(self) -> bool:
        return self._at > 0

    @property
    def can_redo(self) -> bool:
        return self._at < len(self._states) - 1


def circles(values: Iterable) -> tuple:
    """``[(x, y, r), ...]`` or ``[{"x", "y", "radius"}, ...]`` -> the state's tuple of circles."""
    out = []
    for c in values:
        out.append((c["x"], c["y"], c["radius"]) if isinstance(c, dict) else tuple(c))
    return tuple(out)
