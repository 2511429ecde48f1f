"""``uavsim watch``: fly a policy live in a pygame window (render_mode "human"); the window loop
and its keys are ``uavsim.app.recording.live``.

On a machine without a display it prints one line pointing to ``uavsim record`` and returns 2.
``--max-frames N`` stops after N shown frames and ``--screenshot FILE.png`` saves the window's
last picture, so the loop runs unattended (tests under a virtual display, scripted demos);
``--keys FRAME:KEY,...`` presses keys at given frames for the same purpose.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from uavsim.app.commands import fail
from uavsim.app.envs import kwargs as envkw
from uavsim.app.recording.live import HELP_LINE, NoWindow, no_display_reason, parse_keys, watch


def register(groups) -> None:
    p = groups.add_parser(
        "watch",
        help="fly a policy live in a window (keys: pause, step, restart, lidar, quit)",
        description="Fly a policy in a scenario in a pygame window, episode after episode, until "
        "the window is closed. Give a CHECKPOINT (a training run's checkpoint.pt or an exported "
        "actor) or --policy random|pursuit|planner. Keys: " + HELP_LINE.replace("right/n", "right arrow/n")
        + ". Needs a display; on a headless machine use `uavsim record ... --out flight.gif`.",
    )
    p.add_argument("checkpoint", nargs="?", metavar="MODEL",
                   help="policy file for agents.load_policy, a shipped model's name (uavsim models), "
                        "or a Stable-Baselines3 model zip (TD3, SAC, PPO)")
    p.add_argument("--policy", choices=("random", "pursuit", "planner"),
                   help="fly without a checkpoint: random actions, the scripted pursuit, or the planner that "
                        "knows the whole map (the upper bound)")
    p.add_argument("--scenario", default=None,
                   help="bundled name or JSON path (default: the map MODEL trained on; simple for --policy)")
    p.add_argument("--seed", type=int, default=0, help="seed of the first reset (default 0)")
    p.add_argument("--fps", type=float, default=30.0, help="frames per second (default 30)")
    p.add_argument("--size", type=int, default=600,
                   help="arena width in pixels (default 600; the HUD panel is added on the right)")
    p.add_argument("--hold", type=float, default=1.0, help="seconds to show each episode's end (default 1)")
    p.add_argument("--noise", action=argparse.BooleanOptionalAction, default=None,
                   help="lidar noise on (--noise) or off (--no-noise); default: as the scenario says")
    p.add_argument("--max-steps", type=int, default=None, help="override the episode step limit")
    envkw.add_argument(p)
    p.add_argument("--max-frames", type=int, default=None, metavar="N",
                   help="stop after N frames shown (default: run until the window is closed)")
    p.add_argument("--screenshot", type=Path, default=None, metavar="FILE.png",
                   help="save the window's last picture to FILE.png when watching ends")
    p.add_argument("--keys", default=None, metavar="FRAME:KEY,...",
                   help="press keys at given frames, e.g. '10:space,20:n,30:q' (scripted demos, tests)")
    p.set_defaults(func=cmd_watch)


def _headless_message(reason: str) -> str:
    return (f"uavsim watch: {reason}; to see a flight on this machine, record it: "
            "uavsim record MODEL --scenario MAP --out flight.gif")


def cmd_watch(args: argparse.Namespace) -> int:
    if (args.checkpoint is None) == (args.policy is None):
        return fail("watch", "give either a MODEL or --policy random|pursuit|planner (not both)")
    reason = no_display_reason()
    if reason is not None:
        print(_headless_message(reason), file=sys.stderr)
        return 2
    try:
        result = watch(args.checkpoint or args.policy, scenario=args.scenario, seed=args.seed, fps=args.fps,
                       size=args.size, hold=args.hold, noise=args.noise, max_steps=args.max_steps,
                       max_frames=args.max_frames, screenshot=args.screenshot, keys=parse_keys(args.keys),
                       env_kwargs=envkw.parse(args.env_kwargs))
    except NoWindow as exc:
        print(_headless_message(str(exc)), file=sys.stderr)
        return 2
    except (ValueError, OSError) as exc:
        return fail("watch", str(exc))
    print(f"watched {result.name} in {result.scenario}: {result.frames} frames, "
          f"{len(result.episodes)} episode(s) finished; episode {result.last[0]} at step {result.last[1]} "
          "when it stopped")
    for ep, outcome, steps in result.episodes:
        print(f"  episode {ep}: {outcome} after {steps} steps")
    if result.screenshot is not None:
        print(f"screenshot -> {result.screenshot}")
    return 0
