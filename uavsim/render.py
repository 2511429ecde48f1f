"""Headless frames of a pursuit episode: ``Renderer(scenario).draw(snapshot) -> (H, W, 3) uint8``.

Drawn in the paper's colours (Fig. 1, 8, 12): a light arena, green obstacles, the pursuer in
blue and the evader in red (each an arrowhead along its heading), the pursuer's perception
disk (lidar range) in translucent cyan, the lidar rays with their hit points, both trails since
reset, and a thin ring of the capture radius around the evader; with a memory guide
(``uavsim.guide``), its waypoint as a purple diamond on a thin line from the pursuer. Beside the arena, on its
right, a side panel holds the HUD (the episode number when one is set, step, distance, outcome)
and a colour legend, so the HUD never hides anything in the arena.

Everything is drawn on an offscreen ``pygame.Surface``: no display, no SDL video driver and no
``pygame.init()`` are needed (only ``pygame.font.init()``). pygame is imported lazily, inside
this module's methods, so ``import uavsim`` never pulls it in.

"human" mode (``show``) needs a display. Without one it warns once and shows nothing, as
Gymnasium's own envs do (CartPole's window then opens on SDL's offscreen driver): so
``gymnasium.utils.env_checker.check_env``, which also makes the env in every declared render
mode, passes on a headless machine. ``uavsim watch`` refuses to start there instead.

Frame size: the arena takes the left ``size`` pixels (``size`` = ``render_size``, the arena's
width in pixels), ``round(size * h / w)`` rows tall, y up as in the world: world ``(x, y)`` is
pixel ``(x * size / w, H - y * H / h)`` (column, row). The panel adds ``Renderer.panel_width``
columns on the right (about 0.22 * size: 133 at 600); the frame is ``max(H, the panel's height)`` rows (the
panel's rows below a very flat arena are panel colour). ``Renderer.frame_shape`` gives it.
"""
from __future__ import annotations

import math
import os
import sys

import numpy as np

from uavsim.params import Scenario
from uavsim.snapshot import Snapshot

# The paper's palette (Fig. 1): blue pursuer, red evader, green obstacles, cyan perception range.
BACKGROUND = (248, 248, 244)
GRID = (232, 232, 226)
BORDER = (90, 90, 90)
OBSTACLE = (86, 168, 82)
OBSTACLE_EDGE = (40, 110, 45)
PURSUER = (30, 90, 215)
PURSUER_TRAIL = (70, 120, 230)
EVADER = (215, 40, 40)
EVADER_TRAIL = (228, 90, 90)
PERCEPTION = (0, 200, 230, 70)
PERCEPTION_EDGE = (0, 160, 200, 170)
RAY_FREE = (0, 150, 185)
RAY_HIT = (255, 130, 0)
CAPTURE_RING = (215, 40, 40)
WAYPOINT = (150, 60, 190)
TEXT = (25, 25, 25)
PANEL = (255, 255, 255)
PANEL_EDGE = (160, 160, 160)
OUTCOME_COLOURS = {
    "captured": (20, 140, 40),
    "collision": (200, 30, 30),
    "out_of_bounds": (200, 30, 30),
    "timeout": (200, 120, 0),
}


def _pygame():
    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
    import pygame

    if not pygame.font.get_init():
        pygame.font.init()
    return pygame


class Renderer:
    """Draws ``Snapshot`` records of one scenario's arena.

    ``size`` is the arena's width in pixels; its height follows the arena's aspect
    (``round(size * h / w)``); the side panel is added on the right (``frame_shape``). ``fps``
    paces ``show`` in "human" mode.

    Settings a caller may change between frames: ``episode_label`` (e.g. "episode 2/3", shown
    in the panel; None: no such line), ``show_lidar`` (the perception disk and the rays),
    ``help_text`` (a line under the frame in the window, for ``uavsim watch``).
    """

    def __init__(self, scenario: Scenario, size: int = 600, fps: float = 30.0) -> None:
        if not isinstance(size, (int, np.integer)) or isinstance(size, bool) or size < 32:
            raise ValueError(f"render size must be an integer >= 32 pixels, got {size!r}")
        self.scenario = scenario
        arena = scenario.arena
        self.width = int(size)
        self.height = max(1, int(round(size * arena.height / arena.width)))
        self.fps = float(fps)
        self._sx = self.width / arena.width
        self._sy = self.height / arena.height
        self._k = self.width / 600.0  # line widths and marker sizes scale with the frame
        self._lw = max(1, int(round(2 * self._k)))
        self._pg = None
        self._surface = None
        self._background = None
        self._background_key: bytes | None = None
        self.episode_label: str | None = None
        self.show_lidar = True
        self.help_text: str | None = None
        self.keys: list[str] = []
        """Names of the keys pressed in the window since the last ``take_keys`` (``pygame.key.name``)."""
        self.closed = False
        """True once the user closed the window (``show`` reopens it on the next call)."""
        self.frames_shown = 0
        """Frames put in a window (none without a display)."""
        self._warned_no_display = False
        self._panel_size: tuple[int, int] | None = None
        self._frame_surface = None
        self._perception = None
        self._font = None
        self._legend = None
        self._window = None
        self._clock = None

    # ------------------------------------------------------------------ mapping
    def to_screen(self, x: float, y: float) -> tuple[float, float]:
        """World coordinates -> pixel coordinates (y flipped: the world's y is up)."""
        return x * self._sx, self.height - y * self._sy

    def _points(self, xy: np.ndarray) -> list[tuple[float, float]]:
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        px = xy[:, 0] * self._sx
        py = self.height - xy[:, 1] * self._sy
        return list(zip(px.tolist(), py.tolist()))

    # ------------------------------------------------------------------ setup
    def _ensure(self):
        if self._pg is None:
            self._pg = _pygame()
        pg = self._pg
        if self._surface is None:
            self._surface = pg.Surface((self.width, self.height))
            self._font = pg.font.Font(None, max(12, int(round(20 * self._k))))
            self._perception = self._make_perception_disk()
            self._legend = self._make_legend()
            self._panel_size = self._measure_panel()
            self._frame_surface = pg.Surface(self._frame_wh())
        return pg

    # ------------------------------------------------------------------ the side panel
    def _pad(self) -> int:
        return int(round(6 * self._k)) + 2

    _WIDEST_LINES = ("episode 000/000", "step 0000", "d = 000.0", "out of bounds")

    def _measure_panel(self) -> tuple[int, int]:
        """(width, height) of the panel's content: four text lines and the legend."""
        pad, font = self._pad(), self._font
        w = max([self._legend.get_width()] + [font.size(t)[0] + 2 * pad for t in self._WIDEST_LINES])
        h = pad + 4 * font.get_linesize() + pad + self._legend.get_height() + pad
        return w + pad, h

    def _frame_wh(self) -> tuple[int, int]:
        pw, ph = self._panel_size
        return self.width + pw, max(self.height, ph)

    @property
    def panel_width(self) -> int:
        """Columns the side panel adds to the right of the arena."""
        self._ensure()
        return self._panel_size[0]

    @property
    def frame_shape(self) -> tuple[int, int, int]:
        """The shape of ``draw``'s frames: (rows, arena width + panel width, 3)."""
        self._ensure()
        w, h = self._frame_wh()
        return h, w, 3

    def _make_perception_disk(self):
        pg = self._pg
        r = max(1, int(round(self.scenario.lidar.range * self._sx)))
        disk = pg.Surface((2 * r + 3, 2 * r + 3), pg.SRCALPHA)
        c = (r + 1, r + 1)
        pg.draw.circle(disk, PERCEPTION, c, r)
        pg.draw.circle(disk, PERCEPTION_EDGE, c, r, width=1)
        return disk

    def _make_legend(self):
        """The static half of the HUD: colour swatches for what is drawn."""
        pg, font = self._pg, self._font
        entries = [
            ("pursuer", PURSUER, "tri"),
            ("evader", EVADER, "tri"),
            ("obstacle", OBSTACLE, "disk"),
            ("lidar hit", RAY_HIT, "line"),
        ]
        if self.scenario.guide is not None:
            entries.append(("waypoint", WAYPOINT, "diamond"))
        labels = [font.render(name, True, TEXT) for name, _, _ in entries]
        sw = int(round(14 * self._k)) + 2
        gap = int(round(6 * self._k)) + 2
        line_h = max(lab.get_height() for lab in labels)
        width = max(lab.get_width() for lab in labels) + sw + 3 * gap
        surf = pg.Surface((width, len(entries) * line_h + gap), pg.SRCALPHA)
        for i, ((_, colour, kind), lab) in enumerate(zip(entries, labels)):
            cy = gap // 2 + i * line_h + line_h // 2
            cx = gap + sw // 2
            if kind == "tri":
                self._arrowhead(surf, colour, cx, cy, 0.0, sw * 0.55)
            elif kind == "diamond":
                self._diamond(surf, colour, cx, cy, sw * 0.45)
            elif kind == "disk":
                pg.draw.circle(surf, colour, (cx, cy), sw // 2)
                pg.draw.circle(surf, OBSTACLE_EDGE, (cx, cy), sw // 2, width=1)
            else:
                pg.draw.line(surf, colour, (cx - sw // 2, cy), (cx + sw // 2, cy), self._lw)
                pg.draw.circle(surf, colour, (cx + sw // 2, cy), max(2, self._lw + 1))
            surf.blit(lab, (2 * gap + sw, cy - lab.get_height() // 2))
        return surf

    def _background_for(self, obstacles: np.ndarray):
        """Arena, grid and obstacles: static within an episode, so drawn once and blitted."""
        key = np.ascontiguousarray(obstacles, dtype=float).tobytes()
        if self._background is not None and key == self._background_key:
            return self._background
        pg = self._pg
        bg = pg.Surface((self.width, self.height))
        bg.fill(BACKGROUND)
        arena = self.scenario.arena
        step = grid_step(max(arena.width, arena.height))
        for gx in np.arange(step, arena.width, step):
            x, _ = self.to_screen(gx, 0)
            pg.draw.line(bg, GRID, (x, 0), (x, self.height))
        for gy in np.arange(step, arena.height, step):
            _, y = self.to_screen(0, gy)
            pg.draw.line(bg, GRID, (0, y), (self.width, y))
        aacircle = getattr(pg.draw, "aacircle", pg.draw.circle)
        for ox, oy, r in np.asarray(obstacles, dtype=float).reshape(-1, 3):
            c = self.to_screen(ox, oy)
            pr = max(1.0, r * self._sx)
            aacircle(bg, OBSTACLE, c, pr)
            aacircle(bg, OBSTACLE_EDGE, c, pr, width=max(1, self._lw // 2))
        pg.draw.rect(bg, BORDER, bg.get_rect(), width=max(1, self._lw))
        self._background, self._background_key = bg, key
        return bg

    # ------------------------------------------------------------------ drawing
    def _arrowhead(self, surf, colour, cx, cy, heading, length):
        """A UAV marker: an arrowhead pointing along ``heading`` (world angle, y up)."""
        c, s = math.cos(heading), -math.sin(heading)  # screen y is down
        pts = []
        for fx, fy in ((1.0, 0.0), (-0.65, 0.62), (-0.35, 0.0), (-0.65, -0.62)):
            pts.append((cx + length * (fx * c - fy * s), cy + length * (fx * s + fy * c)))
        pg = self._pg
        pg.draw.polygon(surf, colour, pts)
        pg.draw.aalines(surf, (20, 20, 20), True, pts)

    def _diamond(self, surf, colour, cx, cy, r):
        self._pg.draw.polygon(surf, colour, [(cx, cy - r), (cx + r, cy), (cx, cy + r), (cx - r, cy)])

    def _trail(self, surf, trail, colour):
        pts = self._points(trail)
        if len(pts) >= 2:
            self._pg.draw.lines(surf, colour, False, pts, self._lw)
            self._pg.draw.aalines(surf, colour, False, pts)
        if pts:  # the start, as in the paper's path figures
            self._pg.draw.circle(surf, colour, pts[0], max(3, int(round(4 * self._k))), width=self._lw)

    def draw(self, snap: Snapshot) -> np.ndarray:
        """One frame of ``snap`` as a fresh uint8 array of ``frame_shape``: the arena on the
        left, the panel on the right."""
        pg = self._ensure()
        surf = self._surface
        surf.blit(self._background_for(snap.obstacles), (0, 0))

        px, py, _pv, ptheta = (float(v) for v in snap.pursuer)
        ex, ey, evx, evy = (float(v) for v in snap.evader)
        psx, psy = self.to_screen(px, py)
        esx, esy = self.to_screen(ex, ey)

        if self.show_lidar:
            disk = self._perception
            surf.blit(disk, (round(psx) - disk.get_width() // 2, round(psy) - disk.get_height() // 2))

        self._trail(surf, snap.evader_trail, EVADER_TRAIL)
        self._trail(surf, snap.pursuer_trail, PURSUER_TRAIL)

        lidar_range = self.scenario.lidar.range
        dist = np.asarray(snap.lidar, dtype=float)
        angles = np.asarray(snap.lidar_angles, dtype=float)
        hit_r = max(2, int(round(3 * self._k)))
        for d, a in zip(dist.tolist(), angles.tolist()) if self.show_lidar else ():
            end = self.to_screen(px + d * math.cos(a), py + d * math.sin(a))
            if d < lidar_range - 1e-9:
                pg.draw.aaline(surf, RAY_HIT, (psx, psy), end, self._lw)
                pg.draw.circle(surf, RAY_HIT, end, hit_r)
            else:
                pg.draw.aaline(surf, RAY_FREE, (psx, psy), end)

        if snap.waypoint is not None and tuple(snap.waypoint) != (ex, ey):  # the guide is detouring
            wsx, wsy = self.to_screen(*snap.waypoint)
            pg.draw.aaline(surf, WAYPOINT, (psx, psy), (wsx, wsy))
            self._diamond(surf, WAYPOINT, wsx, wsy, max(3.0, 5 * self._k))

        capture = self.scenario.episode.capture_radius * self._sx
        if capture >= 2:
            pg.draw.circle(surf, CAPTURE_RING, (esx, esy), capture, width=1)

        marker = max(6.0, 11 * self._k)
        self._arrowhead(surf, EVADER, esx, esy, math.atan2(evy, evx) if (evx or evy) else 0.0, marker)
        self._arrowhead(surf, PURSUER, psx, psy, ptheta, marker)

        frame = self._frame_surface
        frame.blit(surf, (0, 0))
        self._draw_panel(frame, snap)
        w, h = frame.get_size()
        raw = pg.image.tobytes(frame, "RGB")
        return np.frombuffer(raw, np.uint8).reshape(h, w, 3).copy()

    def _draw_panel(self, frame, snap: Snapshot) -> None:
        """The HUD and the legend, right of the arena (x >= ``self.width``): never over it."""
        pg, font, pad = self._pg, self._font, self._pad()
        x0 = self.width
        fw, fh = frame.get_size()
        pg.draw.rect(frame, PANEL, (x0, 0, fw - x0, fh))
        pg.draw.line(frame, PANEL_EDGE, (x0, 0), (x0, fh - 1))
        line_h = font.get_linesize()
        lines = [(self.episode_label, TEXT), (f"step {snap.step}", TEXT), (f"d = {snap.distance:.1f}", TEXT)]
        if snap.outcome is not None:
            lines.append((snap.outcome.replace("_", " "), OUTCOME_COLOURS.get(snap.outcome, TEXT)))
        for row, (text, colour) in enumerate(lines):  # fixed rows: nothing moves between frames
            if text:
                frame.blit(font.render(text, True, colour), (x0 + pad, pad + row * line_h))
        y = pad + 4 * line_h + pad  # the legend stays put whichever lines are shown
        frame.blit(self._legend, (x0 + pad // 2, y))

    # ------------------------------------------------------------------ human mode
    def can_show(self) -> bool:
        """Whether ``show`` puts frames in a window: False on a machine without a display, where
        ``show`` does nothing (the first call says so in a warning, later ones are silent)."""
        if self._window is not None:
            return True
        problem = display_problem()
        if problem is None:
            return True
        if not self._warned_no_display:
            self._warned_no_display = True
            from gymnasium import logger  # Gymnasium's warning channel, as its envs and checkers use

            logger.warn(
                f'render_mode="human" shows nothing: it needs a display, and {problem}. Use '
                'render_mode="rgb_array" (or `uavsim record` for a GIF/MP4) on a headless machine.',
                stacklevel=3,
            )
        return False

    def show(self, frame: np.ndarray) -> None:
        """Put ``frame`` in a pygame window (render_mode "human"). Without a display it shows
        nothing and warns once (``can_show``); a display that is set but cannot open a window
        (a wrong ``DISPLAY``) is a ``RuntimeError``.

        With ``help_text`` set, a line of it is shown under the frame. Key presses are kept in
        ``keys`` (``take_keys``); closing the window sets ``closed``."""
        frame = np.ascontiguousarray(frame, dtype=np.uint8)
        if frame.ndim != 3 or frame.shape[2] != 3:
            raise ValueError(f"show() needs an (H, W, 3) uint8 frame, got shape {frame.shape}")
        if not self.can_show():
            return
        pg = self._ensure()
        strip = self._font.get_linesize() + self._pad() if self.help_text else 0
        size = (frame.shape[1], frame.shape[0] + strip)
        if self._window is None or self._window.get_size() != size:
            try:
                pg.display.init()
                self._window = pg.display.set_mode(size)
            except pg.error as exc:
                raise RuntimeError(
                    f'render_mode="human" could not open a window: {exc}. '
                    'Use render_mode="rgb_array" on a headless machine.'
                ) from exc
            pg.display.set_caption(f"uavsim: {self.scenario.name}")
            self._clock = pg.time.Clock()
            self.closed = False
        image = pg.image.frombuffer(frame.tobytes(), (frame.shape[1], frame.shape[0]), "RGB")
        self._window.blit(image, (0, 0))
        if strip:
            self._window.fill(PANEL, (0, frame.shape[0], size[0], strip))
            pg.draw.line(self._window, PANEL_EDGE, (0, frame.shape[0]), (size[0], frame.shape[0]))
            text = self._font.render(self.help_text, True, TEXT)
            self._window.blit(text, (self._pad(), frame.shape[0] + (strip - text.get_height()) // 2))
        for event in pg.event.get():
            if event.type == pg.QUIT:
                self.closed = True
                self._close_window()
                return
            if event.type == pg.KEYDOWN:
                self.keys.append(pg.key.name(event.key))
        pg.display.flip()
        self.frames_shown += 1
        self._clock.tick(self.fps)

    def take_keys(self) -> list[str]:
        """The keys pressed since the last call (oldest first), e.g. ``["space", "right"]``."""
        keys, self.keys = self.keys, []
        return keys

    def press(self, name: str) -> None:
        """Queue a key press in the window's event queue, as if typed (scripted demos, tests)."""
        pg = self._ensure()
        if self._window is not None:
            pg.event.post(pg.event.Event(pg.KEYDOWN, key=pg.key.key_code(name)))

    def save_window(self, path) -> None:
        """Save what the window shows now (frame and help line) as an image (PNG by suffix)."""
        if self._window is None:
            raise RuntimeError("no window is open")
        self._pg.image.save(self._window, str(path))

    def _close_window(self) -> None:
        if self._window is not None:
            self._window = None
            self._clock = None
            self._pg.display.quit()

    def close(self) -> None:
        """Release the window (if any) and the surfaces; safe to call more than once."""
        self._close_window()
        self._surface = self._background = self._perception = None
        self._font = self._legend = None
        self._background_key = None


def display_problem() -> str | None:
    """Why a window cannot open here (None when it may): on Linux, no X11/Wayland display and
    no SDL video driver that shows anything (``dummy`` and ``offscreen`` draw nowhere; they are
    fine for ``Renderer.show`` in tests, so only a missing display counts here)."""
    if not sys.platform.startswith("linux"):
        return None
    if any(os.environ.get(v) for v in ("DISPLAY", "WAYLAND_DISPLAY", "SDL_VIDEODRIVER")):
        return None
    return "none was found (DISPLAY and WAYLAND_DISPLAY are unset)"


def grid_step(extent: float) -> float:
    """A round grid spacing giving about 4-10 lines across ``extent`` world units."""
    raw = extent / 6.0
    mag = 10 ** math.floor(math.log10(raw))
    for m in (1, 2, 5, 10):
        if raw <= m * mag:
            return m * mag
    return 10 * mag
