"""Headless frames of a pursuit episode: ``Renderer(scenario).draw(snapshot) -> (H, W, 3) uint8``.

Drawn in the paper's colours (Fig. 1, 8, 12): a light arena, green obstacles, the pursuer in
blue and the evader in red (each an arrowhead along its heading), the pursuer's perception
disk (lidar range) in translucent cyan, the lidar rays with their hit points, both trails since
reset, a thin ring of the capture radius around the evader, and a small HUD (step, distance,
outcome) with a colour legend.

Everything is drawn on an offscreen ``pygame.Surface``: no display, no SDL video driver and no
``pygame.init()`` are needed (only ``pygame.font.init()``). pygame is imported lazily, inside
this module's methods, so ``import uavsim`` never pulls it in. The frame covers exactly the
arena, y up as in the world: world ``(x, y)`` is pixel ``(x * W / w, H - y * H / h)``.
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
TEXT = (25, 25, 25)
HUD_BOX = (255, 255, 255, 200)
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

    ``size`` is the frame width in pixels; the height follows the arena's aspect
    (``round(size * h / w)``). ``fps`` paces ``show`` in "human" mode.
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
        self._hud_corner = (False, False)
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
        return pg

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
        step = _grid_step(max(arena.width, arena.height))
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
        self._hud_corner = self._emptiest_corner(obstacles)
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

    def _trail(self, surf, trail, colour):
        pts = self._points(trail)
        if len(pts) >= 2:
            self._pg.draw.lines(surf, colour, False, pts, self._lw)
            self._pg.draw.aalines(surf, colour, False, pts)
        if pts:  # the start, as in the paper's path figures
            self._pg.draw.circle(surf, colour, pts[0], max(3, int(round(4 * self._k))), width=self._lw)

    def draw(self, snap: Snapshot) -> np.ndarray:
        """One frame of ``snap`` as a fresh (H, W, 3) uint8 array."""
        pg = self._ensure()
        surf = self._surface
        surf.blit(self._background_for(snap.obstacles), (0, 0))

        px, py, _pv, ptheta = (float(v) for v in snap.pursuer)
        ex, ey, evx, evy = (float(v) for v in snap.evader)
        psx, psy = self.to_screen(px, py)
        esx, esy = self.to_screen(ex, ey)

        disk = self._perception
        surf.blit(disk, (round(psx) - disk.get_width() // 2, round(psy) - disk.get_height() // 2))

        self._trail(surf, snap.evader_trail, EVADER_TRAIL)
        self._trail(surf, snap.pursuer_trail, PURSUER_TRAIL)

        lidar_range = self.scenario.lidar.range
        dist = np.asarray(snap.lidar, dtype=float)
        angles = np.asarray(snap.lidar_angles, dtype=float)
        hit_r = max(2, int(round(3 * self._k)))
        for d, a in zip(dist.tolist(), angles.tolist()):
            end = self.to_screen(px + d * math.cos(a), py + d * math.sin(a))
            if d < lidar_range - 1e-9:
                pg.draw.aaline(surf, RAY_HIT, (psx, psy), end, self._lw)
                pg.draw.circle(surf, RAY_HIT, end, hit_r)
            else:
                pg.draw.aaline(surf, RAY_FREE, (psx, psy), end)

        capture = self.scenario.episode.capture_radius * self._sx
        if capture >= 2:
            pg.draw.circle(surf, CAPTURE_RING, (esx, esy), capture, width=1)

        marker = max(6.0, 11 * self._k)
        self._arrowhead(surf, EVADER, esx, esy, math.atan2(evy, evx) if (evx or evy) else 0.0, marker)
        self._arrowhead(surf, PURSUER, psx, psy, ptheta, marker)

        self._draw_hud(surf, snap)
        raw = pg.image.tobytes(surf, "RGB")
        return np.frombuffer(raw, np.uint8).reshape(self.height, self.width, 3).copy()

    def _draw_hud(self, surf, snap: Snapshot) -> None:
        pg, font = self._pg, self._font
        pad = int(round(6 * self._k)) + 2
        lines = [font.render(f"step {snap.step}   d = {snap.distance:.1f}", True, TEXT)]
        if snap.outcome is not None:
            colour = OUTCOME_COLOURS.get(snap.outcome, TEXT)
            lines.append(font.render(snap.outcome.replace("_", " "), True, colour))
        legend = self._legend
        w = max([legend.get_width()] + [ln.get_width() + 2 * pad for ln in lines])
        h = sum(ln.get_height() for ln in lines) + legend.get_height() + pad
        box = pg.Surface((w, h), pg.SRCALPHA)
        box.fill(HUD_BOX)
        y = pad // 2
        for ln in lines:
            box.blit(ln, (pad, y))
            y += ln.get_height()
        box.blit(legend, (0, y))
        pg.draw.rect(box, (160, 160, 160), box.get_rect(), width=1)
        right, bottom = self._hud_corner
        surf.blit(box, (self.width - w - pad if right else pad, self.height - h - pad if bottom else pad))

    def _hud_size(self) -> tuple[int, int]:
        """The HUD box's size with two text lines (its largest)."""
        line_h = self._font.get_linesize()
        pad = int(round(6 * self._k)) + 2
        w = max(self._legend.get_width(), self._font.size("step 0000   d = 000.0")[0] + 2 * pad)
        return w, 2 * line_h + self._legend.get_height() + pad

    def _emptiest_corner(self, obstacles: np.ndarray) -> tuple[bool, bool]:
        """(right, bottom) of the corner where the HUD hides the least obstacle area: chosen
        once per layout, so it does not jump around during an episode. Top left on a tie."""
        w, h = self._hud_size()
        obstacles = np.asarray(obstacles, dtype=float).reshape(-1, 3)
        if len(obstacles) == 0:
            return False, False
        gx, gy = np.meshgrid(np.linspace(0, w, 12), np.linspace(0, h, 8))
        best, best_cost = (False, False), None
        for right, bottom in ((False, False), (True, False), (False, True), (True, True)):
            sx = (self.width - w + gx) if right else gx
            sy = (self.height - h + gy) if bottom else gy
            wx, wy = sx.ravel() / self._sx, (self.height - sy.ravel()) / self._sy
            inside = np.zeros(wx.shape, bool)
            for ox, oy, r in obstacles:
                inside |= (wx - ox) ** 2 + (wy - oy) ** 2 <= r * r
            cost = int(inside.sum())
            if best_cost is None or cost < best_cost:
                best, best_cost = (right, bottom), cost
        return best

    # ------------------------------------------------------------------ human mode
    def show(self, frame: np.ndarray) -> None:
        """Put ``frame`` in a pygame window (render_mode "human"); needs a display."""
        pg = self._ensure()
        frame = np.ascontiguousarray(frame, dtype=np.uint8)
        if frame.ndim != 3 or frame.shape[2] != 3:
            raise ValueError(f"show() needs an (H, W, 3) uint8 frame, got shape {frame.shape}")
        if self._window is None:
            if sys.platform.startswith("linux") and not any(
                os.environ.get(v) for v in ("DISPLAY", "WAYLAND_DISPLAY", "SDL_VIDEODRIVER")
            ):
                raise RuntimeError(
                    'render_mode="human" needs a display, and none was found (DISPLAY and '
                    'WAYLAND_DISPLAY are unset). Use render_mode="rgb_array" (or '
                    "`uavsim record` for a GIF/MP4) on a headless machine."
                )
            try:
                pg.display.init()
                self._window = pg.display.set_mode((frame.shape[1], frame.shape[0]))
            except pg.error as exc:
                raise RuntimeError(
                    f'render_mode="human" could not open a window: {exc}. '
                    'Use render_mode="rgb_array" on a headless machine.'
                ) from exc
            pg.display.set_caption(f"uavsim: {self.scenario.name}")
            self._clock = pg.time.Clock()
        image = pg.image.frombuffer(frame.tobytes(), (frame.shape[1], frame.shape[0]), "RGB")
        self._window.blit(image, (0, 0))
        for event in pg.event.get():
            if event.type == pg.QUIT:
                self._close_window()
                return
        pg.display.flip()
        self._clock.tick(self.fps)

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


def _grid_step(extent: float) -> float:
    """A round grid spacing giving about 4-10 lines across ``extent`` world units."""
    raw = extent / 6.0
    mag = 10 ** math.floor(math.log10(raw))
    for m in (1, 2, 5, 10):
        if raw <= m * mag:
            return m * mag
    return 10 * mag
