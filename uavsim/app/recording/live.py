"""Flying a policy live in a pygame window (render_mode "human"), the loop behind ``uavsim watch``.

Keys (also shown under the frame): space pauses and resumes, right arrow or n steps one frame
while paused, r restarts the episode, l toggles the lidar fan (perception disk and rays), q or
Esc quits; closing the window quits too. Episodes follow one another until then (the first reset
is seeded with ``seed``, the next ones continue the env's RNG, as ``uavsim record`` does).
``max_frames``, ``screenshot`` and a key script (``parse_keys``) let the loop run unattended
(tests under a virtual display, scripted demos).
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Any, NamedTuple

from uavsim.app.envs import kwargs as envkw

HELP_LINE = "space pause   right/n step   r restart   l lidar   q quit"
QUIT_KEYS = ("q", "escape")
STEP_KEYS = ("right", "n")
NO_WINDOW_DRIVERS = ("dummy", "offscreen")
"""SDL video drivers that open no visible window: watching with them shows nothing."""


def no_display_reason() -> str | None:
    """Why no window can be shown here, or None when one may be (pygame may still fail)."""
    from uavsim.render import display_problem

    driver = os.environ.get("SDL_VIDEODRIVER", "").strip().lower()
    if driver in NO_WINDOW_DRIVERS:
        return f"SDL_VIDEODRIVER={driver} opens no window"
    problem = display_problem()
    return None if problem is None else f"no display ({problem})"


def parse_keys(script: str | None) -> dict[int, list[str]]:
    """'10:space,20:n' -> {10: ["space"], 20: ["n"]} (frame numbers from 1)."""
    out: dict[int, list[str]] = {}
    for item in (script or "").split(","):
        item = item.strip()
        if not item:
            continue
        frame, sep, key = item.partition(":")
        if not sep or not frame.strip().isdigit() or not key.strip():
            raise ValueError(f"--keys: {item!r} is not FRAME:KEY (e.g. 10:space)")
        out.setdefault(int(frame), []).append(key.strip().lower())
    return out


class NoWindow(RuntimeError):
    """pygame could not open a window."""


class Watched(NamedTuple):
    """What a watch showed."""

    name: str
    scenario: str
    frames: int
    """Frames shown."""
    episodes: list
    """(episode number from 1, outcome, steps) of each episode that ended."""
    last: tuple
    """(episode number, steps) of the episode on screen when watching stopped."""
    screenshot: Path | None


class Controls:
    """The keys' effect, apart from pygame (so it can be tested without a window)."""

    def __init__(self) -> None:
        self.paused = False
        self.step_once = False
        self.restart = False
        self.quit = False
        self.toggle_lidar = False

    def handle(self, key: str) -> None:
        if key in QUIT_KEYS:
            self.quit = True
        elif key == "space":
            self.paused = not self.paused
        elif key in STEP_KEYS and self.paused:
            self.step_once = True
        elif key == "r":
            self.restart = True
        elif key == "l":
            self.toggle_lidar = not self.toggle_lidar

    def advance(self) -> bool:
        """Whether the next frame steps the env (consumes a single step)."""
        if not self.paused:
            return True
        if self.step_once:
            self.step_once = False
            return True
        return False


def watch(policy: str | os.PathLike, *, scenario: Any = None, seed: int = 0, fps: float = 30.0, size: int = 600,
          hold: float = 1.0, noise: bool | None = None, max_steps: int | None = None,
          max_frames: int | None = None, screenshot: str | os.PathLike | None = None,
          keys: dict[int, list[str]] | None = None, env_kwargs: dict[str, Any] | None = None) -> Watched:
    """Fly ``policy`` (a policy file, or "random" / "pursuit" / "planner") in a window until it is closed,
    q/Esc is pressed or ``max_frames`` frames were shown. The env comes from ``uavsim.app.envs``
    as for ``record``. Raises ``NoWindow`` when pygame cannot open a window, ``ValueError`` for
    bad arguments."""
    if not fps > 0:
        raise ValueError(f"--fps must be > 0, got {fps}")
    if hold < 0:
        raise ValueError(f"--hold must be >= 0, got {hold}")
    if max_frames is not None and max_frames < 1:
        raise ValueError(f"--max-frames must be >= 1, got {max_frames}")
    screenshot = Path(screenshot) if screenshot is not None else None
    if screenshot is not None and screenshot.suffix.lower() not in (".png", ".bmp", ".tga", ".jpg", ".jpeg"):
        raise ValueError(f"--screenshot must end in .png (or .bmp/.jpg), got {str(screenshot)!r}")
    from uavsim.app.recording.video import flight
    from uavsim.render import display_problem

    problem = display_problem()  # without a display, human mode shows nothing: nothing to watch
    if problem is not None:
        raise NoWindow(f"no display ({problem})")
    settings = envkw.merge(env_kwargs, noise=noise, max_steps=max_steps)
    env, act, name, choice = flight(policy, scenario, settings, render_mode="human", size=size, seed=seed)
    try:
        frames, episodes, last = _loop(env, act, seed, fps, hold, max_frames, screenshot, keys or {})
        return Watched(name, choice.label, frames, episodes, last, screenshot)
    finally:
        env.close()


def _loop(env, act, seed, fps, hold, max_frames, screenshot, script) -> tuple[int, list, tuple[int, int]]:
    renderer = env.unwrapped.renderer
    renderer.fps = fps
    renderer.help_text = HELP_LINE
    controls = Controls()
    episodes: list = []
    number = 1
    hold_frames = int(round(hold * fps))

    def shown() -> int:
        return renderer.frames_shown

    def begin(reset_seed):
        renderer.episode_label = f"episode {number}"
        try:
            return env.reset(seed=reset_seed)[0]
        except RuntimeError as exc:  # the window could not open (render_mode "human" shows on reset)
            raise NoWindow(str(exc)) from None

    obs = begin(seed)
    steps = 0
    ended_at = None  # frame the episode ended on, while its end is held
    while True:
        for key in script.pop(shown(), []):
            renderer.press(key)
        for key in renderer.take_keys():
            controls.handle(key)
        if renderer.closed or controls.quit or (max_frames is not None and shown() >= max_frames):
            break
        renderer.show_lidar = not controls.toggle_lidar
        renderer.help_text = ("PAUSED   " if controls.paused else "") + HELP_LINE
        if controls.restart:
            controls.restart = False
            ended_at, steps = None, 0
            obs = begin(None)
            continue
        if ended_at is not None:  # hold the final frame, then the next episode
            env.render()
            if not controls.paused and shown() - ended_at >= hold_frames:
                ended_at, steps = None, 0
                number += 1
                obs = begin(None)
            continue
        if not controls.advance():
            env.render()  # paused: keep the window live (keys, lidar toggle)
            continue
        obs, _reward, terminated, truncated, info = env.step(act(obs))
        steps += 1
        if terminated or truncated:
            episodes.append((number, info.get("outcome"), steps))
            ended_at = shown()
    if screenshot is not None and renderer._window is not None:
        screenshot.parent.mkdir(parents=True, exist_ok=True)
        renderer.save_window(screenshot)
    return shown(), episodes, (number, steps)
