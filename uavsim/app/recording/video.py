"""Recording flights to a GIF or MP4 (and a PNG of each final frame), and what a flight flies.

``flight`` builds the env and the policy and checks them against each other; ``record``, ``watch``
and the editor all fly through it, so a recorded seed is the episode ``uavsim evaluate`` flew.
Heavy libraries (pygame, imageio, torch) are imported inside the functions.
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from uavsim.app.envs import kwargs as envkw
from uavsim.policies import pursuit_policy


VIDEO_SUFFIXES = (".gif", ".mp4")


# ---------------------------------------------------------------------------- record
def _pad_even(frame: np.ndarray) -> np.ndarray:
    """yuv420p needs even dimensions: pad one row/column by repeating the edge (never resize)."""
    h, w = frame.shape[:2]
    if h % 2 == 0 and w % 2 == 0:
        return frame
    return np.pad(frame, ((0, h % 2), (0, w % 2), (0, 0)), mode="edge")


def gif_frame(frame: np.ndarray):
    """One frame as a 256-colour Pillow image, quantised now (fast octree, no dithering).

    This is the conversion Pillow's GIF writer (which imageio's pillow plugin calls) would do
    at save time with its slower median cut: about 3 ms instead of 20 ms a frame at 600 px,
    and a third of the memory while the episode is being recorded.
    """
    from PIL import Image

    return Image.fromarray(frame).quantize(colors=256, method=Image.Quantize.FASTOCTREE,
                                           dither=Image.Dither.NONE)


def write_gif(path: Path, frames: list, durations_ms: list[float]) -> None:
    """Save quantised frames as a looping GIF, atomically; ``durations_ms`` per frame (GIF: 10 ms steps)."""
    from agents.fileio import atomic_write

    durations = [max(20, int(round(d / 10.0)) * 10) for d in durations_ms]
    atomic_write(path, lambda f: frames[0].save(f, format="GIF", save_all=True, append_images=frames[1:],
                                                duration=durations, loop=0))


def png_paths(out: Path, episodes: int) -> list[Path]:
    """Where the final-frame PNGs go: OUT with .png, or OUT_ep1.png ... for several episodes."""
    if episodes == 1:
        return [out.with_suffix(".png")]
    return [out.with_name(f"{out.stem}_ep{i + 1}.png") for i in range(episodes)]


class Recording(NamedTuple):
    name: str
    """What flew: the checkpoint path, "random actions" or "scripted pursuit"."""
    episodes: list
    """(episode number from 1, outcome, steps, return) per episode."""
    pngs: list
    """The final-frame PNGs, one per episode."""
    dims: str
    """Frame size as written ("600x600", and the padding an MP4 needed)."""
    scenario: str = ""
    """The map flown in, as named (``uavsim.app.envs.EnvChoice.label``)."""
    scenario_hash: str = ""
    """``uavsim.scenario.scenario_hash`` of the map as flown (settings applied)."""


def record(policy: str | os.PathLike, *, scenario: Any = None, out: str | os.PathLike, episodes: int = 1,
           seed: int = 0, fps: float = 20.0, size: int = 600, hold: float = 1.0, noise: bool | None = None,
           max_steps: int | None = None, env_kwargs: dict[str, Any] | None = None,
           progress: bool = False, announce: bool = True) -> Recording:
    """Fly ``policy`` (a policy file, or "random" / "pursuit" / "planner") and write ``out`` (.gif or .mp4)
    plus a PNG of each episode's final frame. The env is resolved by ``uavsim.app.envs``: the
    map defaults to the one the policy trained on (simple for "random" / "pursuit" / "planner"), and
    ``noise`` / ``max_steps`` / ``env_kwargs`` (more settings, as ``--env-kwargs`` gives them)
    override it only when given; a trained agent keeps the sensor and reward it trained with
    (``announce``: say which were applied); ``progress``: a bar on stderr. Raises ``ValueError``
    for bad arguments."""
    out = Path(out)
    if out.suffix.lower() not in VIDEO_SUFFIXES:
        raise ValueError(f"--out must end in .gif or .mp4, got {str(out)!r}")
    if episodes < 1:
        raise ValueError(f"--episodes must be >= 1, got {episodes}")
    if not fps > 0:
        raise ValueError(f"--fps must be > 0, got {fps}")
    if hold < 0:
        raise ValueError(f"--hold must be >= 0, got {hold}")
    from uavsim.app import envs

    settings = envkw.merge(env_kwargs, noise=noise, max_steps=max_steps)
    env, act, name, choice = flight(policy, scenario, settings, render_mode="rgb_array", size=size, seed=seed,
                                    announce=announce)
    try:
        rec = _record_episodes(env, act, name, out, episodes, seed, fps, hold, progress)
        return rec._replace(scenario=choice.label, scenario_hash=envs.scenario_meta(env)["scenario_hash"])
    finally:
        env.close()


def flight(policy: str | os.PathLike, scenario: Any, settings: dict[str, Any], *, render_mode: str, size: int,
           seed: int, announce: bool = True):
    """What ``record`` and ``watch`` fly: the env (resolved by ``uavsim.app.envs.choose_flight_env``
    from the map the policy trained on, ``scenario`` and ``settings``; ``announce``: print the
    training settings it applied) and the policy ("random", "pursuit", "planner", a policy file, a shipped
    model's name or a Stable-Baselines3 zip), checked against each other.
    Returns (env, act, name, choice); the caller closes the env."""
    from uavsim.app.zoo import catalog
    from uavsim.app import envs
    from uavsim.app.evaluation.results import numpy_actor

    loaded = None if policy in ("random", "pursuit", "planner") else _load(policy)
    trained = (loaded.run or {}) if loaded is not None else {}
    # on a map given: the sensor and reward it trained with, unless ``settings`` (the command line) set them
    choice = envs.choose_flight_env(env_id=envs.DEFAULT_ENV, scenario=scenario, trained=trained, settings=settings,
                                    name=policy, announce=announce)
    env = envs.make_env(choice, render_mode=render_mode, render_size=size)
    try:
        if loaded is not None:
            envs.check_policy_fits(policy, loaded, choice, env, env_given=False)
            catalog.check_spaces(policy, loaded, env)  # a Stable-Baselines3 zip's spaces
            envs.warn_training_mismatch(trained, choice, env)
            # the NumPy actor `uavsim evaluate` flies: a recorded seed is the evaluated episode (torch's
            # float32 kernels differ from it in the last bits, which flips outcomes in dense maps)
            act, name = numpy_actor(loaded), str(policy)
        elif policy == "random":
            env.action_space.seed(seed)
            act, name = (lambda obs: env.action_space.sample()), "random actions"
        elif policy == "planner":  # reads the env's state each step: the same flight as uavsim evaluate's
            from uavsim.app.evaluation.planner import DESCRIPTION, EnvPlanner

            act, name = EnvPlanner(env), DESCRIPTION
        else:
            act, name = pursuit_policy(env.unwrapped.scenario), "scripted pursuit"
    except BaseException:
        env.close()
        raise
    return env, act, name, choice


def _load(policy: str | os.PathLike):
    try:
        from uavsim.app.zoo.catalog import load_policy  # agents.load_policy, model names, SB3 zips

        return load_policy(policy)
    except (ValueError, OSError) as exc:
        msg = str(exc)
        raise ValueError(msg if str(policy) in msg else f"{policy}: {msg}") from None


def _record_episodes(env, policy, name: str, out: Path, episodes: int, seed: int, fps: float,
                     hold: float, progress: bool = False) -> Recording:
    """One frame after the reset and after every step (``agents.rollout`` hooks); the final
    frame of each episode held for ``hold`` seconds and saved as a PNG."""
    import imageio.v3 as iio

    from agents.fileio import atomic_write
    from agents.rollout import run_episodes

    frame_ms = 1000.0 / fps
    hold_frames = int(round(hold * fps))
    out.parent.mkdir(parents=True, exist_ok=True)
    pngs = png_paths(out, episodes)
    sink = _FrameSink(out, fps)
    last: list[np.ndarray] = []

    def on_reset(obs, info) -> None:
        last[:] = [env.render()]
        sink.emit(last[0], frame_ms)

    def on_step(t) -> None:
        last[:] = [env.render()]
        if t.index % 25 == 0:
            bar.set_postfix_str(f"step {t.index}")
        if not (t.terminated or t.truncated):
            sink.emit(last[0], frame_ms)

    def before_reset(i: int) -> None:  # "episode 2/3" on the frames of a multi-episode recording
        renderer = getattr(env.unwrapped, "renderer", None)
        if renderer is not None and episodes > 1:
            renderer.episode_label = f"episode {i + 1}/{episodes}"

    bar = _progress_bar(episodes, progress)
    results = []
    try:
        for ep in run_episodes(env, policy, episodes, seed=seed, before_reset=before_reset,
                               on_reset=on_reset, on_step=on_step):
            sink.hold(last[0], frame_ms, hold_frames)
            atomic_write(pngs[ep.index], lambda f: iio.imwrite(f, last[0], extension=pngs[ep.index].suffix))
            results.append((ep.index + 1, ep.info.get("outcome"), ep.steps, ep.episode_return))
            bar.update(1)
        sink.finish()
    finally:
        bar.close()
        sink.close()
    h, w = last[0].shape[:2]
    dims = f"{w}x{h}"
    if sink.mp4 is not None and (w % 2 or h % 2):
        dims += f", padded to {w + w % 2}x{h + h % 2} for yuv420p"
    return Recording(name, results, pngs, dims)


class _NoBar:
    def update(self, n: int = 1) -> None: ...
    def set_postfix_str(self, s: str) -> None: ...
    def close(self) -> None: ...


def _progress_bar(episodes: int, progress: bool):
    """A tqdm bar over the episodes (the step of the current one as its postfix), or nothing."""
    if not progress:
        return _NoBar()
    from tqdm import tqdm

    return tqdm(total=episodes, unit="ep", desc="record", dynamic_ncols=True)


class _FrameSink:
    """Frames to a GIF (quantised now, written at close) or streamed to an MP4."""

    def __init__(self, out: Path, fps: float) -> None:
        self.out = out
        self.gif_frames: list = []
        self.gif_durations: list[float] = []
        self.mp4 = None
        if out.suffix.lower() == ".mp4":
            import imageio.v2 as iio2

            # macro_block_size=1 with even dims: ffmpeg gets the frame as drawn, no silent resize.
            self.mp4 = iio2.get_writer(out, format="FFMPEG", mode="I", fps=fps, codec="libx264",
                                       pixelformat="yuv420p", macro_block_size=1, ffmpeg_log_level="error")

    def emit(self, frame: np.ndarray, duration_ms: float) -> None:
        if self.mp4 is not None:
            self.mp4.append_data(_pad_even(frame))
        else:
            self.gif_frames.append(gif_frame(frame))
            self.gif_durations.append(duration_ms)

    def hold(self, frame: np.ndarray, frame_ms: float, hold_frames: int) -> None:
        """The final frame, held: in a GIF one frame shown longer (Pillow would merge identical
        frames anyway), in an MP4 the frame repeated."""
        if self.mp4 is not None:
            for _ in range(1 + hold_frames):
                self.mp4.append_data(_pad_even(frame))
        else:
            self.emit(frame, frame_ms * (1 + hold_frames))

    def finish(self) -> None:
        """Write the GIF (an MP4 is complete once closed)."""
        if self.mp4 is None:
            write_gif(self.out, self.gif_frames, self.gif_durations)

    def close(self) -> None:
        if self.mp4 is not None:
            self.mp4.close()
