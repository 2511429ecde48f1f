"""What the mouse and the keys do to the map: ``Editor``, over world coordinates (no pygame).

``press`` / ``motion`` / ``release`` / ``wheel`` take world coordinates and a pick tolerance in
world units (the view converts pixels); ``key`` takes a key name as pygame names it (``"z"``,
``"delete"``, ``"["``) and the modifiers held. A left press on empty arena adds a circle, on a
circle selects it and starts a drag (the body moves it, the rim resizes it); a right press
deletes the circle under the pointer; the wheel resizes the circle under the pointer (else the
selected one). Each finished gesture is one undo step.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from . import model as M

NUDGE_FAST = 10
"""Arrow keys move the selected circle one snap step; with shift, this many."""
WHEEL_FAST = 5
"""A wheel notch changes the radius by one snap step; with shift, this many."""


@dataclass
class _Drag:
    index: int
    mode: str  # "move" or "resize"
    dx: float  # pointer offset from the centre at the press (move), or from the rim (resize)
    dy: float
    start: M.MapState
    moved: bool = False


class Editor:
    """The editing state: undo history, the selected circle, a drag in progress, and ``note``
    (what the last action did, for the status line)."""

    def __init__(self, state: M.MapState, *, snap: float = 1.0, new_radius: float = 10.0) -> None:
        if snap < 0:
            raise ValueError(f"--snap must be >= 0, got {snap}")
        if not new_radius > 0:
            raise ValueError(f"--radius must be > 0, got {new_radius}")
        self.history = M.History(state)
        self.snap = float(snap)
        self.new_radius = float(new_radius)
        self.selected: int | None = None
        self.note = ""
        self._drag: _Drag | None = None
        self._live: M.MapState | None = None  # the state while a drag is in progress

    # ------------------------------------------------------------------ state
    @property
    def state(self) -> M.MapState:
        """The map as shown now (a drag in progress included)."""
        return self._live if self._live is not None else self.history.current

    @property
    def dragging(self) -> bool:
        """A drag has moved something (the live check runs on circles only meanwhile)."""
        return self._drag is not None and self._drag.moved

    @property
    def pressed(self) -> bool:
        """The mouse button is down on a circle (a drag may follow)."""
        return self._drag is not None

    def _step(self) -> float:
        return self.snap if self.snap > 0 else 1.0

    def _commit(self, state: M.MapState, note: str) -> bool:
        pushed = self.history.push(state)
        if pushed:
            self.note = note
        return pushed

    def _name(self, i: int) -> str:
        return self._name_in(self.state, i)

    # ------------------------------------------------------------------ mouse
    def press(self, x: float, y: float, button: int = 1, tolerance: float = 1.0) -> None:
        if self._drag is not None:
            return
        state = self.state
        hit = M.hit_test(state, x, y, tolerance)
        if button == 3:
            if hit is not None:
                self.delete(hit[0])
            return
        if button != 1:
            return
        if hit is None:
            if not (0 <= x <= float(state.width) and 0 <= y <= float(state.height)):
                self.note = "click inside the arena to add a circle"
                return
            new = M.add_circle(state, x, y, self.new_radius, self.snap)
            self.selected = len(new.obstacles) - 1
            self._commit(new, f"added {self._name_in(new, self.selected)}")
            return
        i, part = hit
        self.selected = i
        cx, cy, r = map(float, state.obstacles[i])
        if part == "rim":
            self._drag = _Drag(i, "resize", math.hypot(x - cx, y - cy) - r, 0.0, state)
        else:
            self._drag = _Drag(i, "move", x - cx, y - cy, state)
        self.note = f"selected {self._name(i)}"

    def motion(self, x: float, y: float) -> None:
        drag = self._drag
        if drag is None:
            return
        drag.moved = True
        if drag.mode == "move":
            self._live = M.move_circle(drag.start, drag.index, x - drag.dx, y - drag.dy, self.snap)
        else:
            cx, cy, _r = map(float, drag.start.obstacles[drag.index])
            self._live = M.resize_circle(drag.start, drag.index, math.hypot(x - cx, y - cy) - drag.dx, self.snap)

    def release(self, x: float, y: float, button: int = 1) -> None:
        drag = self._drag
        if drag is None or button != 1:
            return
        if drag.moved:
            self.motion(x, y)
        live, self._drag, self._live = self._live, None, None
        if live is None:
            return
        i = drag.index
        if drag.mode == "move":
            self._commit(live, f"moved obstacles[{i}] to ({live.obstacles[i][0]}, {live.obstacles[i][1]})")
        else:
            self.new_radius = float(live.obstacles[i][2])
            self._commit(live, f"resized obstacles[{i}] to radius {live.obstacles[i][2]}")

    def wheel(self, dy: float, x: float, y: float, tolerance: float = 1.0, fast: bool = False) -> None:
        if self._drag is not None or dy == 0:
            return
        hit = M.hit_test(self.state, x, y, tolerance)
        i = hit[0] if hit is not None else self.selected
        if i is None:
            self.note = "scroll over a circle (or select one) to resize it"
            return
        self.selected = i
        r = float(self.state.obstacles[i][2]) + dy * self._step() * (WHEEL_FAST if fast else 1)
        new = M.resize_circle(self.state, i, r, self.snap)
        self.new_radius = float(new.obstacles[i][2])
        self._commit(new, f"resized obstacles[{i}] to radius {new.obstacles[i][2]}")

    # ------------------------------------------------------------------ keys
    def key(self, name: str, mods: frozenset | set = frozenset()) -> bool:
        """Apply an editing key; False when ``name`` is not one (the session handles it)."""
        if self._drag is not None:
            return name in ("z", "y", "delete", "backspace")  # swallowed mid-drag
        ctrl, shift = "ctrl" in mods, "shift" in mods
        if ctrl and (name == "y" or (name == "z" and shift)):
            self.redo()
        elif ctrl and name == "z":
            self.undo()
        elif name in ("delete", "backspace"):
            if self.selected is None:
                self.note = "click a circle to select it, then Delete removes it"
            else:
                self.delete(self.selected)
        elif name in ("left", "right", "up", "down") and not ctrl:
            self.nudge(name, NUDGE_FAST if shift else 1)
        elif name in ("[", "]", "-", "="):
            self.resize_arena(name)
        elif name == "tab":
            n = len(self.state.obstacles)
            self.selected = None if n == 0 else (0 if self.selected is None else (self.selected + 1) % n)
            self.note = "" if self.selected is None else f"selected {self._name(self.selected)}"
        else:
            return False
        return True

    def undo(self) -> None:
        self.note = "undone" if self.history.undo() else "nothing to undo"
        self._fix_selection()

    def redo(self) -> None:
        self.note = "redone" if self.history.redo() else "nothing to redo"
        self._fix_selection()

    def delete(self, i: int) -> None:
        name = self._name(i)
        self._commit(M.delete_circle(self.state, i), f"deleted {name}")
        self.selected = None

    def nudge(self, direction: str, times: int) -> None:
        if self.selected is None:
            self.note = "select a circle to move it with the arrow keys"
            return
        i, d = self.selected, self._step() * times
        x, y, _r = map(float, self.state.obstacles[i])
        dx, dy = {"left": (-d, 0), "right": (d, 0), "up": (0, d), "down": (0, -d)}[direction]
        new = M.move_circle(self.state, i, x + dx, y + dy, self.snap)
        self._commit(new, f"moved obstacles[{i}] to ({new.obstacles[i][0]}, {new.obstacles[i][1]})")

    def resize_arena(self, key: str) -> None:
        s, step = self.state, M.ARENA_STEP
        w, h = float(s.width), float(s.height)
        w += {"[": -step, "]": step}.get(key, 0)
        h += {"-": -step, "=": step}.get(key, 0)
        new = M.set_arena(s, w, h)
        if not self._commit(new, f"arena {new.width} x {new.height}"):
            self.note = f"the arena stays {s.width} x {s.height} (at least {M.tidy(M.MIN_ARENA)} a side)"

    def _fix_selection(self) -> None:
        if self.selected is not None and self.selected >= len(self.state.obstacles):
            self.selected = None

    @staticmethod
    def _name_in(state: M.MapState, i: int) -> str:
        x, y, r = state.obstacles[i]
        return f"obstacles[{i}] (x={x}, y={y}, radius={r})"
