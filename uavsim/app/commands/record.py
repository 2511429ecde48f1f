"""``uavsim record``: flags -> ``uavsim.app.recording.video.record``."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path


from uavsim.app.commands import fail
from uavsim.app.envs import kwargs as envkw
from uavsim.app.recording.video import record


def register(groups) -> None:
    p = groups.add_parser(
        "record",
        help="record episodes to a GIF or MP4 (plus a PNG of each final frame)",
        description="Fly a policy in a scenario and record it. Give a CHECKPOINT (a training run's "
        "checkpoint.pt or an exported actor), or --policy random|pursuit|planner to look at a map before "
        "any training. Writes OUT (.gif or .mp4) and a PNG of each episode's final frame, with "
        "the whole path, next to it.",
    )
    p.add_argument("checkpoint", nargs="?", metavar="CHECKPOINT",
                   help="policy file for agents.load_policy, a shipped model's name (uavsim models), "
                        "or a Stable-Baselines3 model zip (TD3, SAC, PPO)")
    p.add_argument("--policy", choices=("random", "pursuit", "planner"),
                   help="fly without a checkpoint: random actions, a scripted pursuit "
                   "(turn toward the evader at full speed), or the planner that knows the whole map "
                   "(uavsim.planner: the upper bound)")
    p.add_argument("--scenario", default=None,
                   help="bundled name or JSON path (default: the map CHECKPOINT trained on; simple for --policy)")
    p.add_argument("--out", required=True, type=Path, help="output file, .gif or .mp4")
    p.add_argument("--episodes", type=int, default=1, help="episodes to record, concatenated (default 1)")
    p.add_argument("--seed", type=int, default=0, help="seed of the first reset (default 0)")
    p.add_argument("--fps", type=float, default=20.0, help="frames per second (default 20; a GIF stores 10 ms steps, so 20, 25, 50 are exact)")
    p.add_argument("--size", type=int, default=600, help="arena width in pixels (default 600; the HUD panel is added on the right)")
    p.add_argument("--hold", type=float, default=1.0,
                   help="seconds to hold each episode's final frame (default 1)")
    p.add_argument("--noise", action=argparse.BooleanOptionalAction, default=None,
                   help="lidar noise on (--noise) or off (--no-noise); default: as the scenario says")
    p.add_argument("--max-steps", type=int, default=None, help="override the episode step limit")
    p.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                   help="a progress bar on stderr (default: when stderr is a terminal)")
    envkw.add_argument(p)
    p.set_defaults(func=cmd_record)


def cmd_record(args: argparse.Namespace) -> int:
    if (args.checkpoint is None) == (args.policy is None):
        return fail("record", "give either a CHECKPOINT or --policy random|pursuit|planner (not both)")
    try:
        rec = record(args.checkpoint or args.policy, scenario=args.scenario, out=args.out, episodes=args.episodes,
                     seed=args.seed, fps=args.fps, size=args.size, hold=args.hold, noise=args.noise,
                     max_steps=args.max_steps, env_kwargs=envkw.parse(args.env_kwargs),
                     progress=sys.stderr.isatty() if args.progress is None else args.progress)
    except (ValueError, OSError) as exc:
        return fail("record", str(exc))
    print(f"recorded {len(rec.episodes)} episode(s) of {rec.name} in {rec.scenario} -> {args.out} ({rec.dims})")
    for ep, outcome, steps, total in rec.episodes:
        print(f"  episode {ep}: {outcome} after {steps} steps, return {total:.2f}")
    for png in rec.pngs:
        print(f"final frame -> {png}")
    return 0
