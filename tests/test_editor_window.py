"""``uavsim edit`` in a real window under a virtual X display (Xvfb): the screenshot shows the
map being edited, circle by circle, with the overlapping one in red."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np

from uavsim.app.editor.view import MARGIN, MARKED
from uavsim.render import BACKGROUND, GRID, OBSTACLE

ROOT = Path(__file__).resolve().parent.parent


def test_the_window_shows_the_circles_and_marks_the_overlapping_one(xvfb, tmp_path):
    path = tmp_path / "drawn.json"
    added = [(60, 240, 20), (150, 60, 25), (230, 200, 15), (252, 212, 12)]  # the last two overlap
    events = [
        {"type": "click", "x": 60, "y": 240},  # radius 10 (--radius)
        {"type": "scroll", "x": 60, "y": 240, "dy": 10},  # -> 20; new circles take the last radius set
        {"type": "click", "x": 150, "y": 60},
        {"type": "drag", "from": [170, 60], "to": [175, 60]},  # its rim: 20 -> 25
        {"type": "click", "x": 230, "y": 200},
        {"type": "drag", "from": [230, 225], "to": [230, 215]},  # 25 -> 15
        {"type": "click", "x": 252, "y": 212},
        {"type": "drag", "from": [267, 212], "to": [264, 212]},  # 15 -> 12
    ]
    events.append({"type": "move", "x": -10, "y": -10})  # the pointer off the arena: no lidar disk
    (tmp_path / "ev.jsonl").write_text("\n".join(json.dumps(e) for e in events))
    shot = tmp_path / "shot.png"
    size = 500
    res = subprocess.run([sys.executable, "-m", "uavsim", "edit", str(path), "--events", str(tmp_path / "ev.jsonl"),
                          "--save", "--size", str(size), "--fps", "500", "--screenshot", str(shot)],
                         env=xvfb, cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr + res.stdout
    saved = [(o["x"], o["y"], o["radius"]) for o in json.loads(path.read_text())["obstacles"]]
    assert saved == added, saved
    assert "warning: obstacles[3]: circle (x=252, y=212, radius=12) overlaps obstacles[2]" in res.stdout

    import imageio.v3 as iio

    img = iio.imread(shot)[..., :3].astype(int)
    scale = size / 300

    def pixel(x, y):
        return img[int(round(MARGIN + (300 - y) * scale)), int(round(MARGIN + x * scale))]

    def near(colour, want, tol=4):
        return np.abs(np.asarray(colour) - np.asarray(want)).max() <= tol

    for i, (x, y, _r) in enumerate(added):
        want = MARKED if i >= 2 else OBSTACLE
        assert near(pixel(x, y), want), (i, pixel(x, y), want)
    # just outside each valid circle, beyond its no-spawn ring: no circle drawn there
    for x, y, r in added[:2]:
        for dx, dy in ((1, 0), (-1, 0), (0, 1), (0, -1)):
            p = pixel(x + dx * (r + 8), y + dy * (r + 8))
            assert near(p, BACKGROUND) or near(p, GRID), (x, y, dx, dy, p)
    # the no-spawn ring (spawn_clearance 5) around a circle is tinted, not background nor obstacle
    ring = pixel(150 + 25 + 2.5, 60)
    assert not near(ring, BACKGROUND, 8) and not near(ring, OBSTACLE, 8), ring
    # points far from every circle and the walls are background (a grid line at most)
    obs = np.array(added, dtype=float)
    gx, gy = np.meshgrid(np.linspace(15, 285, 28), np.linspace(15, 285, 28))
    pts = np.stack([gx.ravel(), gy.ravel()], 1)
    clear = np.min(np.hypot(pts[:, None, 0] - obs[None, :, 0], pts[:, None, 1] - obs[None, :, 1]) - obs[None, :, 2],
                   axis=1) > 12
    plain = [near(pixel(x, y), BACKGROUND) or near(pixel(x, y), GRID) for x, y in pts[clear]]
    assert len(plain) > 400 and np.mean(plain) >= 0.97, np.mean(plain)
