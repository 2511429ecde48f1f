"""``uavsim record``, ``uavsim plot`` and ``uavsim scenario preview``.

``record`` is the library function behind ``uavsim record`` (``demo`` and ``tools/reproduce.py``
call it). Heavy libraries (pygame, imageio, matplotlib, torch) are imported inside the commands.
"""
from __future__ import annotations

import argparse
import math
import os
import sys
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

VIDEO_SUFFIXES = (".gif", ".mp4")


def register(groups) -> None:
    p = groups.add_parser(
        "record",
        help="record episodes to a GIF or MP4 (plus a PNG of each final frame)",
        description="Fly a policy in a scenario and record it. Give a CHECKPOINT (a training run's "
        "checkpoint.pt or an exported actor), or --policy random|pursuit to look at a map before "
        "any training. Writes OUT (.gif or .mp4) and a PNG of each episode's final frame, with "
        "the whole path, next to it.",
    )
    p.add_argument("checkpoint", nargs="?", metavar="CHECKPOINT", help="policy file for agents.load_policy")
    p.add_argument("--policy", choices=("random", "pursuit"),
                   help="fly without a checkpoint: random actions, or a scripted pursuit "
                   "(turn toward the evader at full speed)")
    p.add_argument("--scenario", default="simple", help="bundled name or JSON path (default: simple)")
    p.add_argument("--out", required=True, type=Path, help="output file, .gif or .mp4")
    p.add_argument("--episodes", type=int, default=1, help="episodes to record, concatenated (default 1)")
    p.add_argument("--seed", type=int, default=0, help="seed of the first reset (default 0)")
    p.add_argument("--fps", type=float, default=20.0, help="frames per second (default 20; a GIF stores 10 ms steps, so 20, 25, 50 are exact)")
    p.add_argument("--size", type=int, default=600, help="frame width in pixels (default 600)")
    p.add_argument("--hold", type=float, default=1.0,
                   help="seconds to hold each episode's final frame (default 1)")
    p.add_argument("--noise", action="store_true", help="lidar noise on (Sec. 5.2)")
    p.add_argument("--max-steps", type=int, default=None, help="override the episode step limit")
    p.set_defaults(func=cmd_record)

    p = groups.add_parser(
        "plot",
        help="training curves of one or more runs (reward, steps, success rate)",
        description="Plot cumulative reward, steps per episode and success rate against episode "
        "from each RUN_DIR/metrics.csv, runs overlaid (like the paper's Figs. 6 and 7).",
    )
    p.add_argument("run_dirs", nargs="+", metavar="RUN_DIR", type=Path)
    p.add_argument("--out", type=Path, default=Path("curves.png"), help="output PNG (default curves.png)")
    p.add_argument("--window", type=int, default=50, help="moving-average window in episodes (default 50)")
    p.set_defaults(func=cmd_plot)

    p = groups.scenario().add_parser(
        "preview",
        help="draw a scenario's map to a PNG",
        description="Draw the map: arena, obstacles, the no-spawn zone, fixed spawns, and the lidar "
        "range and capture radius to scale. For a per-episode generator, one sample layout.",
    )
    p.add_argument("file", metavar="FILE", help="scenario JSON file or bundled name")
    p.add_argument("--out", type=Path, default=Path("map.png"), help="output PNG (default map.png)")
    p.add_argument("--size", type=int, default=900, help="picture width in pixels (default 900)")
    p.add_argument("--seed", type=int, default=0, help="seed of the sample layout for a per-episode generator")
    p.set_defaults(func=cmd_preview)


def _fail(command: str, message: str) -> int:
    print(f"uavsim {command}: error: {message}", file=sys.stderr)
    return 2


# ---------------------------------------------------------------------------- record
def pursuit_policy(scenario, avoid_gain: float = 15.0):
    """A scripted pursuer from the observation alone: steer toward the evader at full speed,
    pushed away from what the lidar sees (a potential field), braking when the way ahead is short.

    Observation layout (SPEC): o9.. are the rays d_i / r_cap (ray offsets from
    ``uavsim.lidar.ray_offsets``), the last entry is alpha / pi, the signed angle from the
    heading to the line of sight. The turn command alpha' / dtheta_max is clipped to [-1, 1].
    """
    from uavsim.lidar import ray_offsets

    lidar = scenario.lidar
    offsets = np.asarray(ray_offsets(lidar), dtype=float)
    n, r_cap = lidar.n_rays, lidar.range
    dtheta_max = scenario.pursuer.dtheta_max
    forward = int(np.argmin(np.abs(offsets)))

    def act(obs: np.ndarray) -> np.ndarray:
        alpha = float(obs[-1]) * np.pi
        d = np.clip(np.asarray(obs[8:8 + n], dtype=float), 0.0, 1.0) * r_cap
        push = np.where(d < r_cap, 1.0 / np.maximum(d, 0.5) - 1.0 / r_cap, 0.0) * avoid_gain
        gx = math.cos(alpha) - float(np.sum(push * np.cos(offsets)))
        gy = math.sin(alpha) - float(np.sum(push * np.sin(offsets)))
        turn = math.atan2(gy, gx)
        throttle = 1.0 if d[forward] > 0.4 * r_cap else -1.0
        return np.array([np.clip(turn / dtheta_max, -1.0, 1.0), throttle], dtype=np.float32)

    return act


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
    """Save quantised frames as a looping GIF; ``durations_ms`` per frame (GIF: 10 ms steps)."""
    durations = [max(20, int(round(d / 10.0)) * 10) for d in durations_ms]
    frames[0].save(path, format="GIF", save_all=True, append_images=frames[1:],
                   duration=durations, loop=0)


def png_paths(out: Path, episodes: int) -> list[Path]:
    """Where the final-frame PNGs go: OUT with .png, or OUT_ep1.png ... for several episodes."""
    if episodes == 1:
        return [out.with_suffix(".png")]
    return [out.with_name(f"{out.stem}_ep{i + 1}.png") for i in range(episodes)]


def cmd_record(args: argparse.Namespace) -> int:
    if (args.checkpoint is None) == (args.policy is None):
        return _fail("record", "give either a CHECKPOINT or --policy random|pursuit (not both)")
    try:
        rec = record(args.checkpoint or args.policy, scenario=args.scenario, out=args.out, episodes=args.episodes,
                     seed=args.seed, fps=args.fps, size=args.size, hold=args.hold, noise=args.noise,
                     max_steps=args.max_steps)
    except (ValueError, OSError) as exc:
        return _fail("record", str(exc))
    print(f"recorded {len(rec.episodes)} episode(s) of {rec.name} in {args.scenario!s} -> {args.out} ({rec.dims})")
    for ep, outcome, steps, total in rec.episodes:
        print(f"  episode {ep}: {outcome} after {steps} steps, return {total:.2f}")
    for png in rec.pngs:
        print(f"final frame -> {png}")
    return 0


class Recording(NamedTuple):
    name: str
    """What flew: the checkpoint path, "random actions" or "scripted pursuit"."""
    episodes: list
    """(episode number from 1, outcome, steps, return) per episode."""
    pngs: list
    """The final-frame PNGs, one per episode."""
    dims: str
    """Frame size as written ("600x600", and the padding an MP4 needed)."""


def record(policy: str | os.PathLike, *, scenario: Any = "simple", out: str | os.PathLike, episodes: int = 1,
           seed: int = 0, fps: float = 20.0, size: int = 600, hold: float = 1.0, noise: bool = False,
           max_steps: int | None = None) -> Recording:
    """Fly ``policy`` (a policy file, or "random" / "pursuit") and write ``out`` (.gif or .mp4)
    plus a PNG of each episode's final frame. Raises ``ValueError`` for bad arguments."""
    out = Path(out)
    if out.suffix.lower() not in VIDEO_SUFFIXES:
        raise ValueError(f"--out must end in .gif or .mp4, got {str(out)!r}")
    if episodes < 1:
        raise ValueError(f"--episodes must be >= 1, got {episodes}")
    if not fps > 0:
        raise ValueError(f"--fps must be > 0, got {fps}")
    if hold < 0:
        raise ValueError(f"--hold must be >= 0, got {hold}")
    import gymnasium as gym

    import uavsim  # noqa: F401  (registers the env)

    overrides: dict[str, Any] = {}
    if noise:
        overrides["noise"] = True
    if max_steps is not None:
        overrides["max_steps"] = max_steps
    env = gym.make(uavsim.ENV_ID, scenario=scenario, render_mode="rgb_array", render_size=size, **overrides)
    try:
        act, name = _policy(env, policy, seed)
        return _record_episodes(env, act, name, out, episodes, seed, fps, hold)
    finally:
        env.close()


def _policy(env, policy: str | os.PathLike, seed: int):
    """(obs -> action, its name) for ``record``."""
    if policy == "random":
        env.action_space.seed(seed)
        return (lambda obs: env.action_space.sample()), "random actions"
    if policy == "pursuit":
        return pursuit_policy(env.unwrapped.scenario), "scripted pursuit"
    try:
        from agents import load_policy

        loaded = load_policy(policy)
    except (ValueError, OSError) as exc:
        msg = str(exc)
        raise ValueError(msg if str(policy) in msg else f"{policy}: {msg}") from None
    from uavsim.app.evaluation import warn_sensor_mismatch

    warn_sensor_mismatch((loaded.run or {}).get("scenario"), env.unwrapped.scenario)
    return loaded, str(policy)


def _record_episodes(env, policy, name: str, out: Path, episodes: int, seed: int, fps: float,
                     hold: float) -> Recording:
    import imageio.v3 as iio

    frame_ms = 1000.0 / fps
    hold_frames = int(round(hold * fps))
    out.parent.mkdir(parents=True, exist_ok=True)
    pngs = png_paths(out, episodes)
    sink = _FrameSink(out, fps)
    results = []
    try:
        for ep in range(episodes):
            obs, info = env.reset(seed=seed if ep == 0 else None)
            frame = env.render()
            sink.emit(frame, frame_ms)
            steps, total = 0, 0.0
            while True:
                obs, reward, terminated, truncated, info = env.step(policy(obs))
                steps += 1
                total += float(reward)
                frame = env.render()
                if terminated or truncated:
                    break
                sink.emit(frame, frame_ms)
            sink.hold(frame, frame_ms, hold_frames)
            iio.imwrite(pngs[ep], frame)
            results.append((ep + 1, info.get("outcome"), steps, total))
        sink.finish()
    finally:
        sink.close()
    h, w = frame.shape[:2]
    dims = f"{w}x{h}"
    if sink.mp4 is not None and (w % 2 or h % 2):
        dims += f", padded to {w + w % 2}x{h + h % 2} for yuv420p"
    return Recording(name, results, pngs, dims)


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


# ---------------------------------------------------------------------------- plot
def cmd_plot(args: argparse.Namespace) -> int:
    from uavsim.app.plotting import plot_curves

    try:
        out = plot_curves(args.run_dirs, args.out, window=args.window)
    except ValueError as exc:
        return _fail("plot", str(exc))
    print(f"training curves of {len(args.run_dirs)} run(s) -> {out}")
    return 0


# ---------------------------------------------------------------------------- scenario preview
def cmd_preview(args: argparse.Namespace) -> int:
    from uavsim.app.plotting import preview_scenario
    from uavsim.scenario import load_scenario

    try:
        scenario = load_scenario(args.file)
    except (ValueError, OSError) as exc:
        return _fail("scenario preview", str(exc))
    obstacles, note = None, None
    gen = scenario.generator
    if gen is not None and gen.per_episode:
        from uavsim.scenario import episode_obstacles

        obstacles = episode_obstacles(scenario, np.random.default_rng(args.seed))
        note = f"one sample layout (seed {args.seed}): obstacles are redrawn every episode"
    try:
        preview_scenario(scenario, args.out, size=args.size, obstacles=obstacles, note=note)
    except ValueError as exc:
        return _fail("scenario preview", str(exc))
    n = len(obstacles) if obstacles is not None else len(scenario.obstacles)
    print(f"{scenario.name}: {n} obstacles -> {args.out}" + (f" ({note})" if note else ""))
    return 0
