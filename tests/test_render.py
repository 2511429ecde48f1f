"""The headless renderer: shape, no display, things drawn where their world coordinates say."""
from __future__ import annotations

import math
import os
import re
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from uavsim.params import ArenaParams, Scenario
from uavsim.render import Renderer
from uavsim.snapshot import Snapshot

ARENA_W, ARENA_H = 300.0, 200.0
SIZE = 600
H = 400  # 600 * 200 / 300


def scenario() -> Scenario:
    return Scenario(name="render-test", arena=ArenaParams(ARENA_W, ARENA_H))


def expected_pixel(x: float, y: float) -> tuple[int, int]:
    """(row, col) of world (x, y), computed from the documented mapping, not from the renderer."""
    col = int(x / ARENA_W * SIZE)
    row = int(H - y / ARENA_H * H)
    return row, col


def make_snap(pursuer=(250.0, 180.0, 2.0, 0.3), evader=(60.0, 30.0, 0.5, -0.8),
              obstacles=((150.0, 60.0, 12.0),), lidar=None, outcome=None, step=5) -> Snapshot:
    angles = pursuer[3] + (np.arange(1, 10) - 5) * 2 * math.pi / 9
    if lidar is None:
        lidar = np.full(9, 15.0)
    ptrail = np.array([[pursuer[0] - 10 * k, pursuer[1] - 3 * k] for k in range(5, -1, -1)])
    etrail = np.array([[evader[0] - 2 * k, evader[1] + 2 * k] for k in range(5, -1, -1)])
    return Snapshot(
        step=step, pursuer=pursuer, evader=evader, lidar=np.asarray(lidar, float),
        lidar_angles=angles, obstacles=np.asarray(obstacles, float).reshape(-1, 3),
        pursuer_trail=ptrail, evader_trail=etrail,
        distance=math.dist(pursuer[:2], evader[:2]), outcome=outcome, reward=None,
    )


@pytest.fixture
def renderer():
    r = Renderer(scenario(), size=SIZE)
    yield r
    r.close()


def test_frame_shape_and_dtype(renderer):
    frame = renderer.draw(make_snap())
    # the arena is SIZE x H; the side panel (HUD, legend) is added on the right
    assert renderer.panel_width > 0 and renderer.frame_shape == (H, SIZE + renderer.panel_width, 3)
    assert frame.shape == renderer.frame_shape
    assert frame.dtype == np.uint8
    assert frame.flags.writeable and frame.flags.c_contiguous


def test_renders_with_no_display_and_no_pygame_at_import():
    code = textwrap.dedent(
        """
        import sys
        import uavsim, uavsim.render
        assert "pygame" not in sys.modules, "pygame imported at uavsim import time"
        from tests.test_render import make_snap, scenario
        r = uavsim.render.Renderer(scenario(), size=600)
        f = r.draw(make_snap())
        import pygame
        assert not pygame.display.get_init()
        print(f.shape[0], f.shape[1] - r.panel_width, f.dtype)
        """
    )
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY", "SDL_VIDEODRIVER")}
    res = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=60,
                         cwd=os.path.dirname(os.path.dirname(__file__)))
    assert res.returncode == 0, res.stderr
    assert "400 600 uint8" in res.stdout
    assert "pygame-ce" not in res.stdout + res.stderr  # the support prompt is hidden


def is_blue(px):
    r, g, b = (int(v) for v in px)
    return b > 150 and r < 90 and b > g + 60


def is_red(px):
    r, g, b = (int(v) for v in px)
    return r > 150 and g < 90 and b < 90


def is_green(px):
    r, g, b = (int(v) for v in px)
    return g > r + 40 and g > b + 40


def test_obstacle_and_uavs_drawn_at_their_world_coordinates(renderer):
    snap = make_snap()
    frame = renderer.draw(snap)
    assert is_green(frame[expected_pixel(150, 60)]), frame[expected_pixel(150, 60)]
    assert is_blue(frame[expected_pixel(250, 180)]), frame[expected_pixel(250, 180)]
    assert is_red(frame[expected_pixel(60, 30)]), frame[expected_pixel(60, 30)]
    # y up: the pursuer's blue marker (y = 180 of 200) sits near the top of the frame, the
    # evader's red one (y = 30) near the bottom
    f = frame[:, :SIZE].astype(int)  # the arena (the panel's legend swatches are right of it)
    blue = (f[..., 2] > 150) & (f[..., 0] < 90) & (f[..., 2] > f[..., 1] + 60)
    red = (f[..., 0] > 150) & (f[..., 1] < 90) & (f[..., 2] < 90)
    assert blue.sum() > 20 and red.sum() > 20
    assert np.nonzero(blue)[0].mean() < 0.2 * H
    assert np.nonzero(red)[0].mean() > 0.75 * H
    # and nothing blue or red where the other one would be if y were not flipped
    assert not is_blue(frame[int(180 / ARENA_H * H), int(250 / ARENA_W * SIZE)])
    # the obstacle's disk is to scale: 12 units = 24 px; inside at 20 px, outside at 30 px
    row, col = expected_pixel(150, 60)
    assert is_green(frame[row, col + 20]) and not is_green(frame[row, col + 30])


def test_uav_positions_move_the_pixels(renderer):
    snap = make_snap(pursuer=(100.0, 100.0, 1.0, 0.0), evader=(200.0, 120.0, 1.0, 0.0), obstacles=())
    frame = renderer.draw(snap)
    assert is_blue(frame[expected_pixel(100, 100)])
    assert is_red(frame[expected_pixel(200, 120)])
    assert not is_blue(frame[expected_pixel(250, 180)])


def test_perception_disk_and_lidar_hits(renderer):
    lidar = np.full(9, 15.0)
    lidar[4] = 6.0  # the forward ray hits something 6 units ahead
    pursuer = (150.0, 100.0, 1.0, 0.0)
    frame = renderer.draw(make_snap(pursuer=pursuer, lidar=lidar, obstacles=()))
    hit = frame[expected_pixel(156, 100)]
    assert hit[0] > 200 and 90 < hit[1] < 180 and hit[2] < 80, hit  # orange hit marker
    # between two rays, inside the disk: background tinted cyan; outside the disk: background
    a = 2 * math.pi / 9 * 1.5
    inside = frame[expected_pixel(150 + 11 * math.cos(a), 100 + 11 * math.sin(a))].astype(int)
    outside = frame[expected_pixel(150 + 19 * math.cos(a), 100 + 19 * math.sin(a))].astype(int)
    assert inside[0] < outside[0] - 30 and inside[2] >= outside[2] - 5, (inside, outside)


def test_obstacles_change_between_episodes(renderer):
    f1 = renderer.draw(make_snap(obstacles=((150.0, 60.0, 12.0),)))
    f2 = renderer.draw(make_snap(obstacles=((100.0, 120.0, 12.0),)))
    assert is_green(f1[expected_pixel(150, 60)]) and not is_green(f2[expected_pixel(150, 60)])
    assert is_green(f2[expected_pixel(100, 120)])


def test_outcome_shown_and_frames_differ(renderer):
    running = renderer.draw(make_snap())
    ended = renderer.draw(make_snap(outcome="captured"))
    assert not np.array_equal(running, ended)


def test_close_is_idempotent_and_draw_after_close_works():
    r = Renderer(scenario(), size=SIZE)
    r.close()  # before any drawing
    r.draw(make_snap())
    r.close()
    r.close()
    assert r.draw(make_snap()).shape == r.frame_shape
    r.close()


def test_size_and_aspect():
    square = Renderer(Scenario(arena=ArenaParams(300, 300)), size=450)
    assert square.draw(make_snap()).shape == (450, 450 + square.panel_width, 3)
    odd = Renderer(scenario(), size=301)
    assert odd.draw(make_snap()).shape == (201, 301 + odd.panel_width, 3) and (odd.width, odd.height) == (301, 201)
    # a very flat arena: the frame is as tall as the panel needs, the arena keeps its aspect
    flat = Renderer(Scenario(arena=ArenaParams(300, 20)), size=300)
    assert flat.height == 20 and flat.draw(make_snap()).shape[0] > 20
    with pytest.raises(ValueError, match="render size"):
        Renderer(scenario(), size=10)


def test_show_without_display_warns_once_and_opens_nothing():
    """No display (as Gymnasium's CartPole on the same machine): show() draws nowhere, says so
    once, and leaves pygame's display alone; a frame of the wrong shape is still an error."""
    code = textwrap.dedent(
        """
        import sys, warnings
        import numpy as np
        from uavsim.params import Scenario
        from uavsim.render import Renderer
        r = Renderer(Scenario())
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            for _ in range(3):
                r.show(np.zeros((600, 600, 3), np.uint8))
        print("WARNINGS", len(caught))
        print("TEXT", caught[0].message)
        print("SHOWN", r.frames_shown, r.can_show())
        print("DISPLAY", "pygame" in sys.modules and sys.modules["pygame"].display.get_init())
        try:
            r.show(np.zeros((600, 600), np.uint8))
        except ValueError as exc:
            print("BAD", exc)
        r.close(); r.close()
        """
    )
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY", "SDL_VIDEODRIVER")}
    res = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    out = res.stdout
    assert "WARNINGS 1\n" in out  # three frames, one warning
    assert 'render_mode="human" shows nothing' in out and "display" in out and "rgb_array" in out
    assert "SHOWN 0 False" in out and "DISPLAY False" in out
    assert "BAD show() needs an (H, W, 3) uint8 frame" in out


def test_show_with_a_display_that_cannot_open_is_a_clear_error():
    """A display is set but no window opens (DISPLAY names no server): that is an error, not
    the silent headless path."""
    code = textwrap.dedent(
        """
        import numpy as np
        from uavsim.params import Scenario
        from uavsim.render import Renderer
        r = Renderer(Scenario())
        try:
            r.show(np.zeros((600, 600, 3), np.uint8))
        except RuntimeError as exc:
            print("ERR", exc)
        r.close()
        """
    )
    env = {k: v for k, v in os.environ.items() if k not in ("WAYLAND_DISPLAY", "SDL_VIDEODRIVER")}
    env.update(DISPLAY=":9999", SDL_VIDEODRIVER="x11")  # no X server on display 9999
    res = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    assert "ERR render_mode=\"human\" could not open a window" in res.stdout and "rgb_array" in res.stdout


def test_show_with_dummy_video_driver():
    code = textwrap.dedent(
        """
        from uavsim.params import Scenario
        from uavsim.render import Renderer
        from tests.test_render import make_snap
        r = Renderer(Scenario(), fps=1000)
        for _ in range(3):
            r.show(r.draw(make_snap()))
        r.close(); r.close()
        print("OK")
        """
    )
    env = dict(os.environ, SDL_VIDEODRIVER="dummy", SDL_AUDIODRIVER="dummy")
    res = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=60,
                         cwd=os.path.dirname(os.path.dirname(__file__)))
    assert res.returncode == 0, res.stderr
    assert "OK" in res.stdout


def test_an_obstacle_where_the_hud_used_to_be_is_visible(renderer):
    # top left, where the legend box sat before it moved to the side panel
    frame = renderer.draw(make_snap(obstacles=((30.0, 180.0, 15.0),)))
    for x, y in ((30, 180), (20, 190), (40, 170)):
        r, g, b = (int(v) for v in frame[expected_pixel(x, y)])
        assert g > r + 60 and g > b + 60, (x, y, (r, g, b))  # full green, nothing over it


def test_no_hud_pixel_inside_the_arena(renderer):
    """Whatever the HUD says (episode, step, distance, outcome), the arena's pixels are the
    scene's alone: only the panel, right of the arena, changes."""
    snap = make_snap(obstacles=((30.0, 180.0, 15.0), (280.0, 20.0, 15.0), (280.0, 180.0, 15.0)))
    plain = renderer.draw(snap)
    renderer.episode_label = "episode 12/30"
    labelled = renderer.draw(snap._replace(step=987, outcome="out_of_bounds", distance=123.4))
    assert np.array_equal(plain[:, :SIZE], labelled[:, :SIZE])
    assert not np.array_equal(plain[:, SIZE:], labelled[:, SIZE:])
    # the panel holds the legend: blue/red/green swatches right of the arena
    panel = labelled[:, SIZE:]
    assert any(is_blue(px) for px in panel.reshape(-1, 3))
    assert any(is_green(px) for px in panel.reshape(-1, 3))


def test_lidar_fan_can_be_hidden(renderer):
    lidar = np.full(9, 15.0)
    lidar[4] = 6.0
    snap = make_snap(pursuer=(150.0, 100.0, 1.0, 0.0), lidar=lidar, obstacles=())
    shown = renderer.draw(snap)
    renderer.show_lidar = False
    hidden = renderer.draw(snap)
    a = 2 * math.pi / 9 * 1.5
    probe = expected_pixel(150 + 11 * math.cos(a), 100 + 11 * math.sin(a))
    assert int(shown[probe][0]) < int(hidden[probe][0]) - 30  # cyan disk, then plain background
    hit = hidden[expected_pixel(156, 100)]
    assert not (hit[0] > 200 and 90 < hit[1] < 180 and hit[2] < 80)  # no orange hit marker


def test_episode_numbers_on_the_frames_of_a_multi_episode_gif(tmp_path, capsys):
    import imageio.v3 as iio

    from uavsim.app.cli import main
    from uavsim.scenario import load_scenario

    out = tmp_path / "three.gif"
    assert main(["record", "--policy", "pursuit", "--scenario", "simple", "--out", str(out), "--episodes", "3",
                 "--max-steps", "4", "--size", "300", "--hold", "0"]) == 0
    steps = [int(n) for n in re.findall(r"after (\d+) steps", capsys.readouterr().out)]
    frames = iio.imread(out, index=None).astype(int)
    assert len(steps) == 3 and frames.shape[0] == sum(s + 1 for s in steps)
    # the panel's first text line, drawn by a reference renderer with each label
    ref = Renderer(load_scenario("simple"), size=300)
    snap = make_snap()

    def label_line(frame_or_label):
        if isinstance(frame_or_label, np.ndarray):
            frame = frame_or_label
        else:
            ref.episode_label = frame_or_label
            frame = ref.draw(snap)
        top = ref._pad()
        return frame[top:top + ref._font.get_linesize(), ref.width + 2:].astype(int).sum(-1) < 300  # the text

    labels = [f"episode {i}/3" for i in (1, 2, 3)]
    masks = {lab: label_line(lab) for lab in labels}
    starts = np.cumsum([0] + [s + 1 for s in steps])
    for ep in range(3):
        for k in (starts[ep], starts[ep + 1] - 1):  # the episode's first and last frame
            got = label_line(frames[k])
            # the line reads as its own label: nearer to it than to either other one
            off = {lab: int((got != m).sum()) for lab, m in masks.items()}
            assert min(off, key=off.get) == labels[ep] and off[labels[ep]] < 0.1 * masks[labels[ep]].sum(), (k, off)
    # one episode: no number
    single = tmp_path / "one.gif"
    assert main(["record", "--policy", "pursuit", "--scenario", "simple", "--out", str(single),
                 "--max-steps", "2", "--size", "300"]) == 0
    assert not label_line(iio.imread(single, index=0)).any() and not label_line(None).any()
