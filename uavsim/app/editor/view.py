"""The editor's window: drawing the map (pygame) and turning pygame events into editor inputs.

Layout: the arena on the left, ``MARGIN`` pixels inside the window's corner, scaled so its longer
side is ``size`` pixels (a circle that leaves the arena shows in the margin); a side panel on
the right (file, arena, selection, the checks, the keys); a status strip at the bottom (the
check's verdict and what the last action did). World ``(x, y)`` is pixel
``(MARGIN + x * scale, MARGIN + (height - y) * scale)``.

Drawn: the grid, the no-spawn zones (``episode.spawn_clearance`` along the walls and around every
circle, orange), the circles (green; red when outside the arena or overlapping another, with
their index), the selection, the lidar range to scale around the pointer (cyan), fixed spawns.
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any

from uavsim.render import BACKGROUND, BORDER, EVADER, GRID, OBSTACLE, OBSTACLE_EDGE, PANEL, PANEL_EDGE, \
    PERCEPTION, PERCEPTION_EDGE, PURSUER, TEXT, grid_step

from .model import hit_test

MARGIN = 28
PANEL_WIDTH = 320
STATUS_LINES = 3
OUTSIDE = (214, 214, 208)
"""The window around the arena."""
MARKED = (222, 60, 55)
MARKED_EDGE = (150, 25, 25)
SELECTED = (30, 60, 160)
CLEARANCE = (255, 160, 40, 70)
OK_TEXT = (20, 130, 40)
BAD_TEXT = (200, 30, 30)
PICK_PIXELS = 6
"""How near (in pixels) the pointer must be to a circle's edge to grab the rim."""

KEY_HELP = (
    "click: add circle / select",
    "drag: move   drag rim or scroll: resize",
    "arrows: nudge (shift x10)   Tab: next",
    "Del or right-click: delete",
    "Ctrl+Z undo   Ctrl+Y / Ctrl+Shift+Z redo",
    "[ ] arena width   - = arena height",
    "f fly the model   g record flight as GIF",
    "t fine-tune an agent on this map",
    "l lidar range   c spawn zones",
    "Ctrl+S save   q / Esc quit",
)


@dataclass
class Scene:
    """What one frame shows (the session fills it in)."""

    state: Any
    """``model.MapState``."""
    doc: dict
    selected: int | None
    marked: dict
    title: str
    info: list
    """Panel lines: (text, colour)."""
    status: list
    """Status strip lines: (text, colour)."""
    show_lidar: bool = True
    show_clearance: bool = True
    flight_frame: Any = None
    """An env frame (H, W, 3) to show over the arena instead of the map, while a model flies."""


def _pygame():
    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
    import pygame

    return pygame


class View:
    """The window. ``open()`` creates it; ``draw(scene)`` paints a frame; ``inputs()`` returns
    the pending events as editor inputs; ``post(item)`` queues a scripted event."""

    def __init__(self, size: int = 640) -> None:
        if size < 200:
            raise ValueError(f"--size must be >= 200 pixels, got {size}")
        self.size = int(size)
        self.pg = _pygame()
        self.window = None
        self.font = None
        self.pointer: tuple[int, int] | None = None
        self.width = self.height = 300.0  # the arena's, updated by draw()

    # ------------------------------------------------------------------ geometry
    @property
    def scale(self) -> float:
        return self.size / max(self.width, self.height)

    def set_arena(self, width: float, height: float) -> None:
        self.width, self.height = float(width), float(height)

    def to_screen(self, x: float, y: float) -> tuple[float, float]:
        s = self.scale
        return MARGIN + x * s, MARGIN + (self.height - y) * s

    def to_world(self, px: float, py: float) -> tuple[float, float]:
        s = self.scale
        return (px - MARGIN) / s, self.height - (py - MARGIN) / s

    def tolerance(self) -> float:
        """The pick tolerance in world units."""
        return PICK_PIXELS / self.scale

    def arena_pixels(self) -> tuple[int, int]:
        return max(1, round(self.width * self.scale)), max(1, round(self.height * self.scale))

    def window_size(self) -> tuple[int, int]:
        return 2 * MARGIN + self.size + PANEL_WIDTH, 2 * MARGIN + self.size + self._status_height()

    def _status_height(self) -> int:
        return STATUS_LINES * 20 + 12

    # ------------------------------------------------------------------ window
    def open(self, caption: str) -> None:
        pg = self.pg
        pg.display.init()
        pg.font.init()
        self.window = pg.display.set_mode(self.window_size())
        pg.display.set_caption(caption)
        self.font = pg.font.Font(None, 20)

    def close(self) -> None:
        if self.window is not None:
            self.window = None
            self.pg.display.quit()

    def screenshot(self, path) -> None:
        self.pg.image.save(self.window, str(path))

    # ------------------------------------------------------------------ events
    def inputs(self) -> list[tuple]:
        """Pending pygame events as ``("press", x, y, button)``, ``("release", x, y, button)``,
        ``("motion", x, y)``, ``("wheel", dy, x, y, shift)``, ``("key", name, mods)``, ``("quit",)``
        (coordinates in world units)."""
        pg, out = self.pg, []
        for ev in pg.event.get():
            if ev.type == pg.QUIT:
                out.append(("quit",))
            elif ev.type in (pg.MOUSEBUTTONDOWN, pg.MOUSEBUTTONUP) and ev.button in (1, 3):
                self.pointer = ev.pos
                kind = "press" if ev.type == pg.MOUSEBUTTONDOWN else "release"
                out.append((kind, *self.to_world(*ev.pos), ev.button))
            elif ev.type == pg.MOUSEMOTION:
                self.pointer = ev.pos
                out.append(("motion", *self.to_world(*ev.pos)))
            elif ev.type == pg.MOUSEWHEEL and self.pointer is not None:
                shift = bool(pg.key.get_mods() & pg.KMOD_SHIFT)
                out.append(("wheel", float(ev.y), *self.to_world(*self.pointer), shift))
            elif ev.type == pg.KEYDOWN:
                mods = set()
                if ev.mod & (pg.KMOD_CTRL | pg.KMOD_META):
                    mods.add("ctrl")
                if ev.mod & pg.KMOD_SHIFT:
                    mods.add("shift")
                out.append(("key", pg.key.name(ev.key), frozenset(mods)))
        return out

    def events_for(self, item: dict) -> list:
        """A scripted event (``script.parse`` checked it) as the pygame events a person would make."""
        pg, kind = self.pg, item["type"]
        if kind == "key":
            mod = (pg.KMOD_CTRL if "ctrl" in item["mods"] else 0) | (pg.KMOD_SHIFT if "shift" in item["mods"] else 0)
            return [pg.event.Event(pg.KEYDOWN, key=pg.key.key_code(item["key"]), mod=mod, unicode="")]
        if kind == "quit":
            return [pg.event.Event(pg.QUIT)]
        button = item.get("button", 1)
        if kind == "scroll":
            return [self._motion(item["x"], item["y"]), pg.event.Event(pg.MOUSEWHEEL, x=0, y=item["dy"], flipped=False)]
        if kind == "move":
            return [self._motion(item["x"], item["y"])]
        if kind in ("down", "up"):
            return [self._button(kind, item["x"], item["y"], button)]
        if kind == "click":
            return [self._motion(item["x"], item["y"]), self._button("down", item["x"], item["y"], button),
                    self._button("up", item["x"], item["y"], button)]
        (x0, y0), (x1, y1), n = item["from"], item["to"], item.get("steps", 5)
        path = [self._motion(x0 + (x1 - x0) * k / n, y0 + (y1 - y0) * k / n) for k in range(1, n + 1)]
        return [self._motion(x0, y0), self._button("down", x0, y0, button), *path, self._button("up", x1, y1, button)]

    def _pixel(self, x: float, y: float) -> tuple[int, int]:
        px, py = self.to_screen(x, y)
        return round(px), round(py)

    def _motion(self, x, y):
        return self.pg.event.Event(self.pg.MOUSEMOTION, pos=self._pixel(x, y), rel=(0, 0), buttons=(0, 0, 0))

    def _button(self, kind, x, y, button):
        t = self.pg.MOUSEBUTTONDOWN if kind == "down" else self.pg.MOUSEBUTTONUP
        return self.pg.event.Event(t, pos=self._pixel(x, y), button=button)

    # ------------------------------------------------------------------ drawing
    def draw(self, scene: Scene) -> None:
        pg, win = self.pg, self.window
        self.set_arena(scene.state.width, scene.state.height)
        win.fill(OUTSIDE)
        aw, ah = self.arena_pixels()
        arena_rect = pg.Rect(MARGIN, MARGIN, aw, ah)
        if scene.flight_frame is not None:
            frame = scene.flight_frame[:ah, :aw]
            image = pg.image.frombuffer(frame.tobytes(), (frame.shape[1], frame.shape[0]), "RGB")
            win.blit(image, arena_rect.topleft)
        else:
            self._draw_map(scene, arena_rect)
        pg.draw.rect(win, BORDER, arena_rect.inflate(2, 2), width=2)
        self._draw_panel(scene)
        self._draw_status(scene)
        pg.display.flip()

    def _draw_map(self, scene: Scene, arena_rect) -> None:
        pg, win, s = self.pg, self.window, self.scale
        state = scene.state
        win.fill(BACKGROUND, arena_rect)
        step = grid_step(max(self.width, self.height))
        x = step
        while x < self.width:
            px, _ = self.to_screen(x, 0)
            pg.draw.line(win, GRID, (px, arena_rect.top), (px, arena_rect.bottom - 1))
            x += step
        y = step
        while y < self.height:
            _, py = self.to_screen(0, y)
            pg.draw.line(win, GRID, (arena_rect.left, py), (arena_rect.right - 1, py))
            y += step
        episode = scene.doc.get("episode", {})
        clearance = float(episode.get("spawn_clearance", 5.0))
        if scene.show_clearance and clearance > 0:
            self._draw_clearance(state, clearance, arena_rect)
        circles = [tuple(map(float, c)) for c in state.obstacles]
        aacircle = getattr(pg.draw, "aacircle", pg.draw.circle)
        for i, (cx, cy, r) in enumerate(circles):
            fill, edge = (MARKED, MARKED_EDGE) if i in scene.marked else (OBSTACLE, OBSTACLE_EDGE)
            c, pr = self.to_screen(cx, cy), max(1.0, r * s)
            aacircle(win, fill, c, pr)
            aacircle(win, edge, c, pr, width=1)
        self._draw_spawns(scene.doc)
        if self.pointer is not None:  # the rim under the pointer: a drag there resizes
            hit = hit_test(state, *self.to_world(*self.pointer), self.tolerance())
            if hit is not None and hit[1] == "rim":
                cx, cy, r = circles[hit[0]]
                pg.draw.circle(win, SELECTED, self.to_screen(cx, cy), r * s, width=1)
        if scene.selected is not None and scene.selected < len(circles):
            cx, cy, r = circles[scene.selected]
            pg.draw.circle(win, SELECTED, self.to_screen(cx, cy), r * s + 3, width=2)
        for i, (cx, cy, r) in enumerate(circles):
            if i in scene.marked or i == scene.selected:
                colour = MARKED_EDGE if i in scene.marked else SELECTED
                label = self.font.render(str(i), True, colour)  # above the circle, clear of its centre
                px, py = self.to_screen(cx, cy + r)
                win.blit(label, (px - label.get_width() // 2, py - label.get_height() - 1))
        if scene.show_lidar and self.pointer is not None and arena_rect.collidepoint(self.pointer):
            lidar = float(scene.doc.get("lidar", {}).get("range", 15.0))
            r = max(2, round(lidar * s))
            disk = pg.Surface((2 * r + 3, 2 * r + 3), pg.SRCALPHA)
            pg.draw.circle(disk, PERCEPTION, (r + 1, r + 1), r)
            pg.draw.circle(disk, PERCEPTION_EDGE, (r + 1, r + 1), r, width=1)
            win.blit(disk, (self.pointer[0] - r - 1, self.pointer[1] - r - 1))
            px, py = self.pointer
            pg.draw.polygon(win, PURSUER, [(px + 6, py), (px - 4, py - 4), (px - 2, py), (px - 4, py + 4)])
            wx, wy = self.to_world(px, py)
            self._text(f"lidar {lidar:g} at ({wx:.0f}, {wy:.0f})", PERCEPTION_EDGE[:3], (px + r + 4, py - 7))

    def _draw_clearance(self, state, c: float, arena_rect) -> None:
        """Where no random spawn may be: a band of ``c`` along the walls and around every circle."""
        pg, s = self.pg, self.scale
        layer = pg.Surface(arena_rect.size, pg.SRCALPHA)
        band = max(1, round(c * s))
        w, h = arena_rect.size
        for rect in ((0, 0, w, band), (0, h - band, w, band), (0, 0, band, h), (w - band, 0, band, h)):
            layer.fill(CLEARANCE, rect)
        for cx, cy, r in (tuple(map(float, o)) for o in state.obstacles):
            px, py = self.to_screen(cx, cy)
            pg.draw.circle(layer, CLEARANCE, (px - arena_rect.left, py - arena_rect.top), (r + c) * s)
        self.window.blit(layer, arena_rect.topleft)

    def _draw_spawns(self, doc: dict) -> None:
        for who, colour in (("pursuer", PURSUER), ("evader", EVADER)):
            spawn = doc.get(who, {}).get("spawn")
            if isinstance(spawn, dict):
                px, py = self.to_screen(float(spawn["x"]), float(spawn["y"]))
                self.pg.draw.polygon(self.window, colour, [(px, py - 7), (px + 6, py + 5), (px - 6, py + 5)])

    def _text(self, text: str, colour, pos) -> int:
        surf = self.font.render(text, True, colour)
        self.window.blit(surf, pos)
        return surf.get_height()

    def wrap(self, text: str, width: int) -> list[str]:
        """``text`` broken at spaces into lines at most ``width`` pixels wide."""
        lines, line = [], ""
        for word in text.split(" "):
            trial = f"{line} {word}" if line else word
            if line and self.font.size(trial)[0] > width:
                lines.append(line)
                line = word
            else:
                line = trial
        return lines + ([line] if line else [])

    def fit(self, text: str, width: int, max_lines: int) -> list[str]:
        """``wrap``, cut to ``max_lines`` lines, the last ending in "..." when text was cut."""
        lines = self.wrap(text, width)
        if len(lines) <= max_lines:
            return lines
        if max_lines <= 0:
            return []
        last = lines[max_lines - 1]
        while last and self.font.size(last + " ...")[0] > width:
            last = last[:-1]
        return lines[:max_lines - 1] + [last.rstrip() + " ..."]

    def _draw_panel(self, scene: Scene) -> None:
        pg, win = self.pg, self.window
        x0 = 2 * MARGIN + self.size
        _w, wh = self.window_size()
        panel = pg.Rect(x0, 0, PANEL_WIDTH, wh - self._status_height())
        win.fill(PANEL, panel)
        pg.draw.line(win, PANEL_EDGE, panel.topleft, panel.bottomleft)
        x, y, inner = x0 + 10, 10, PANEL_WIDTH - 20
        y += self._text(scene.title, TEXT, (x, y)) + 6
        help_top = panel.bottom - 10 - len(KEY_HELP) * self.font.get_linesize()
        for text, colour in scene.info:
            for line in self.wrap(text, inner):
                if y + self.font.get_linesize() > help_top - 8:
                    break
                y += self._text(line, colour, (x, y))
        pg.draw.line(win, PANEL_EDGE, (x0, help_top - 6), (x0 + PANEL_WIDTH, help_top - 6))
        for n, line in enumerate(KEY_HELP):
            self._text(line, TEXT, (x, help_top + n * self.font.get_linesize()))

    def _draw_status(self, scene: Scene) -> None:
        pg, win = self.pg, self.window
        w, wh = self.window_size()
        top = wh - self._status_height()
        win.fill(PANEL, (0, top, w, self._status_height()))
        pg.draw.line(win, PANEL_EDGE, (0, top), (w, top))
        lines = []
        for n, (text, colour) in enumerate(scene.status):  # the last entry (what just happened): the lines left
            room = STATUS_LINES - len(lines) if n == len(scene.status) - 1 else STATUS_LINES - 1 - len(lines)
            lines += [(line, colour) for line in self.fit(text, w - 20, room)]
        for n, (line, colour) in enumerate(lines):
            self._text(line, colour, (10, top + 6 + n * 20))
