"""``uavsim watch``: the real command in a real window under a virtual X display (Xvfb), and its
one-line answer on a machine without a display."""
from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from uavsim.app.recording.live import HELP_LINE, Controls, parse_keys

from conftest import HEADLESS  # the xvfb fixture is in conftest.py too

ROOT = Path(__file__).resolve().parent.parent


def uavsim(*args: str, env: dict, timeout: float = 90) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "uavsim", *args], env=env, cwd=ROOT, capture_output=True,
                          text=True, timeout=timeout)


# ---------------------------------------------------------------------------- no display
@pytest.mark.parametrize("driver", [None, "dummy"])
def test_no_display_says_so_in_one_line_and_points_to_record(driver):
    env = dict(HEADLESS, **({"SDL_VIDEODRIVER": driver} if driver else {}))
    res = uavsim("watch", "--policy", "pursuit", "--scenario", "simple", env=env)
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, res.stderr
    assert "Traceback" not in res.stderr and res.stdout == ""
    assert "display" in lines[0] or "no window" in lines[0]
    assert "uavsim record" in lines[0] and "--out flight.gif" in lines[0]


def test_bad_arguments_are_one_line_errors(capsys):
    from uavsim.app.cli import main

    assert main(["watch"]) == 2
    assert "give either a MODEL or --policy" in capsys.readouterr().err
    with pytest.raises(ValueError, match="FRAME:KEY"):
        parse_keys("space")
    assert parse_keys("3:l, 10:Space,10:n") == {3: ["l"], 10: ["space", "n"]}


def test_keys_pause_step_restart_toggle_quit():
    c = Controls()
    assert c.advance() and c.advance()  # running: every frame steps
    c.handle("n")
    assert not c.step_once  # n steps only while paused
    c.handle("space")
    assert not c.advance() and not c.advance()
    c.handle("right")
    assert c.advance() and not c.advance()  # exactly one step
    c.handle("n")
    assert c.advance() and not c.advance()
    c.handle("space")
    assert c.advance()
    c.handle("l")
    assert c.toggle_lidar
    c.handle("l")
    assert not c.toggle_lidar
    c.handle("r")
    assert c.restart and not c.quit
    c.handle("escape")
    assert c.quit
    assert "space" in HELP_LINE and "q quit" in HELP_LINE


# ---------------------------------------------------------------------------- a real window


def last_step(stdout: str) -> int:
    return int(re.search(r"at step (\d+) when it stopped", stdout).group(1))


def test_window_screenshot_shows_the_map(xvfb, tmp_path):
    from uavsim.render import BACKGROUND, GRID, OBSTACLE, Renderer
    from uavsim.scenario import load_scenario

    shot = tmp_path / "shot.png"
    # the lidar fan off from frame 2 (it would tint obstacles near the pursuer)
    res = uavsim("watch", "--policy", "pursuit", "--scenario", "simple", "--max-frames", "15", "--fps", "500",
                 "--keys", "1:l", "--screenshot", str(shot), env=xvfb)
    assert res.returncode == 0, res.stderr
    assert "15 frames" in res.stdout and f"screenshot -> {shot}" in res.stdout
    import imageio.v3 as iio

    img = iio.imread(shot)[..., :3].astype(int)
    sc = load_scenario("simple")
    ref = Renderer(sc, size=600)
    h, w, _ = ref.frame_shape
    assert img.shape[1] == w and img.shape[0] > h  # the frame, and the help line under it
    sx, sy = 600 / sc.arena.width, ref.height / sc.arena.height

    def pixel(x, y):
        return img[min(ref.height - 1, int(ref.height - y * sy)), min(599, int(x * sx))]

    obstacles = np.array([(o.x, o.y, o.radius) for o in sc.obstacles])
    assert len(obstacles) >= 3
    for ox, oy, _r in obstacles:  # every obstacle's centre is obstacle-coloured
        assert np.abs(pixel(ox, oy) - OBSTACLE).max() <= 3, (ox, oy, pixel(ox, oy))
    # points far from every obstacle (and the walls) are background: grid points 20+ units clear
    gx, gy = np.meshgrid(np.linspace(15, sc.arena.width - 15, 25), np.linspace(15, sc.arena.height - 15, 25))
    pts = np.stack([gx.ravel(), gy.ravel()], 1)
    clear = np.min(np.hypot(pts[:, None, 0] - obstacles[None, :, 0], pts[:, None, 1] - obstacles[None, :, 1])
                   - obstacles[None, :, 2], axis=1) > 20
    far = pts[clear]
    assert len(far) >= 50
    plain = [min(np.abs(pixel(x, y) - BACKGROUND).max(), np.abs(pixel(x, y) - GRID).max()) <= 3 for x, y in far]
    assert np.mean(plain) >= 0.95, np.mean(plain)  # a UAV or its trail may cover a few
    # the help line is drawn under the frame, the panel right of the arena: dark text pixels
    assert (img[h:].sum(-1) < 300).sum() > 50
    assert (img[:h, 600:].sum(-1) < 300).sum() > 50


def test_keys_in_the_window_pause_step_restart_quit(xvfb):
    run = lambda keys, frames="20": uavsim("watch", "--policy", "pursuit", "--max-frames", frames,  # noqa: E731
                                           "--fps", "500", "--keys", keys, env=xvfb)
    paused = run("5:space")
    stepped = run("5:space,10:n,12:right")
    assert paused.returncode == stepped.returncode == 0, paused.stderr + stepped.stderr
    assert "20 frames" in paused.stdout
    assert last_step(paused.stdout) < 10  # paused early: far fewer steps than frames
    assert last_step(stepped.stdout) == last_step(paused.stdout) + 2  # one step per key
    restarted = run("5:r")
    assert last_step(restarted.stdout) < 19 - 4  # the episode began again
    quit_ = run("8:q", frames="200")
    assert quit_.returncode == 0 and re.search(r": (8|9) frames", quit_.stdout), quit_.stdout


def test_episodes_follow_one_another(xvfb):
    res = uavsim("watch", "--policy", "pursuit", "--scenario", "simple", "--max-steps", "5", "--hold", "0",
                 "--max-frames", "20", "--fps", "500", env=xvfb)
    assert res.returncode == 0, res.stderr
    assert re.findall(r"episode (\d): timeout after 5 steps", res.stdout)[:2] == ["1", "2"]


def test_env_kwargs_and_model_names_reach_the_window(xvfb):
    # the same settings path as record: --env-kwargs max_steps=4 ends every episode at step 4,
    # and a shipped model's name loads like a file
    res = uavsim("watch", "mptd3-simple", "--scenario", "simple", "--env-kwargs", "max_steps=4", "--hold", "0",
                 "--max-frames", "15", "--fps", "500", env=xvfb)
    assert res.returncode == 0, res.stderr
    assert re.findall(r"episode 1: \w+ after (\d+) steps", res.stdout) and "after 4 steps" in res.stdout
    bad = uavsim("watch", "--policy", "pursuit", "--env-kwargs", "capture_radius=-1", "--max-frames", "2", env=xvfb)
    assert bad.returncode == 2 and "--env-kwargs capture_radius" in bad.stderr and "Traceback" not in bad.stderr
