"""Gymnasium's env checker, render check included, on a machine without a display.

``check_env`` (without ``skip_render_check``) re-makes the env in every declared render mode,
"human" too, and renders it. Gymnasium's CartPole passes that on a headless machine (its window
opens on SDL's offscreen driver); uavsim's env must as well. The check runs in a subprocess with
DISPLAY, WAYLAND_DISPLAY and SDL_VIDEODRIVER unset, so it takes the real headless path whatever
the machine running the tests has.
"""
from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
NO_DISPLAY = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY", "SDL_VIDEODRIVER")}

CHECK = textwrap.dedent(
    """
    import json, sys, warnings
    import gymnasium as gym
    import numpy as np
    import uavsim
    from gymnasium.utils.env_checker import check_env

    kwargs = json.loads(sys.argv[1])
    env = gym.make("uavsim/Pursuit-v0", **kwargs)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env)  # no skip_render_check: it makes and renders a "human" env too
    env.close()
    import pygame
    human = gym.make("uavsim/Pursuit-v0", scenario="simple", render_mode="human")
    human.reset(seed=0)
    shown, display_init = human.unwrapped.renderer.frames_shown, pygame.display.get_init()
    human.close()
    print(json.dumps({"warnings": [str(w.message) for w in caught], "display_init": display_init,
                      "frames_shown": shown}))
    """
)


@pytest.mark.parametrize("kwargs", [{"scenario": "simple"}, {"scenario": "complex", "render_mode": "rgb_array"}],
                         ids=["no-render-mode", "rgb_array"])
def test_check_env_with_its_render_check_passes_without_a_display(kwargs):
    if importlib.util.find_spec("pygame") is None:
        pytest.skip("pygame is not installed (the render extra)")
    res = subprocess.run([sys.executable, "-c", CHECK, json.dumps(kwargs)], env=NO_DISPLAY, cwd=ROOT,
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr[-3000:]
    report = json.loads(res.stdout.strip().splitlines()[-1])
    # the one thing said: "human" shows nothing here (once, though check_env renders it twice)
    human = [w for w in report["warnings"] if 'render_mode="human"' in w]
    assert len(human) == 1, report["warnings"]
    assert "needs a display" in human[0] and "rgb_array" in human[0]
    # besides, only Gymnasium's advice to check env.unwrapped (users call it on gym.make, as here)
    others = [w for w in report["warnings"] if w not in human]
    assert all("We recommend using the raw environment" in w for w in others), others
    assert report["display_init"] is False and report["frames_shown"] == 0  # no window, nothing drawn


def test_with_a_display_human_mode_still_opens_its_window(xvfb):
    """The same check under a virtual X display: the "human" env shows its frames, silently."""
    if importlib.util.find_spec("pygame") is None:
        pytest.skip("pygame is not installed (the render extra)")
    res = subprocess.run([sys.executable, "-c", CHECK, json.dumps({"scenario": "simple"})], env=xvfb, cwd=ROOT,
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr[-3000:]
    report = json.loads(res.stdout.strip().splitlines()[-1])
    assert not [w for w in report["warnings"] if 'render_mode="human"' in w], report["warnings"]
    assert report["display_init"] is True and report["frames_shown"] == 1  # the reset's frame, in a window
