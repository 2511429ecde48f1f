"""``uavsim evaluate``: flags -> ``uavsim.app.evaluation.checkpoint`` (a policy file, a shipped model, or a scripted policy)."""
from __future__ import annotations

import argparse
import sys

from uavsim.app.commands import fail
from agents.cpu import DEFAULT_THREADS
from uavsim.app.evaluation.checkpoint import evaluate_checkpoint, evaluate_scripted
from uavsim.app.envs import kwargs as envkw
from uavsim.app.evaluation.results import format_rates, format_table


def register(groups) -> None:
    e = groups.add_parser(
        "evaluate", help="evaluate a checkpoint's deterministic policy (or the scripted pursuit, or the planner)",
        description="Run the deterministic policy of CHECKPOINT (training checkpoint or exported actor), or "
                    "--policy pursuit|planner, for N episodes; prints the capture rate (episodes that end "
                    "captured), the tracking rate (1 - collision - out of bounds: episodes without a failure), the "
                    "collision/out-of-bounds/timeout rates, mean steps and path length, and writes them as JSON "
                    "(docs/MODEL.md defines both rates).")
    e.add_argument("checkpoint", nargs="?", metavar="CHECKPOINT",
                   help="checkpoint.pt of a run, an exported actor file, a shipped model's name (uavsim models), "
                        "or a Stable-Baselines3 model zip (TD3, SAC, PPO)")
    e.add_argument("--policy", choices=("pursuit", "planner"), default=None,
                   help="evaluate without a checkpoint: the scripted pursuit, or the planner that knows the whole "
                        "map (uavsim.planner: the upper bound; flown one episode after another); the map "
                        "defaults to simple")
    e.add_argument("--scenario", default=None, help="scenario to evaluate on (default: the map the run trained on)")
    e.add_argument("--episodes", type=int, default=1000, help="test episodes (default 1000, as the paper)")
    e.add_argument("--noise", action=argparse.BooleanOptionalAction, default=None,
                   help="lidar noise on (--noise) or off (--no-noise); default: as the scenario says (with no "
                        "--scenario: the map the run trained on, noise as trained)")
    e.add_argument("--seed", type=int, default=12345, help="seed of the first test episode (default 12345)")
    e.add_argument("--out", default=None, metavar="FILE.json",
                   help="result JSON (default results/eval-RUN-MAP-sSEED-nEPISODES-HASH.json, RUN = the "
                        "checkpoint's folder, HASH = 8 hex digits of the test settings: map content, noise, "
                        "env kwargs, episodes, seed)")
    e.add_argument("--overwrite", action="store_true",
                   help="replace the result file even when it holds a result of other settings or another "
                        "checkpoint (without it that is refused)")
    e.add_argument("--env", default=None, metavar="ID", help="Gymnasium env id (default: the training env)")
    e.add_argument("--threads", type=int, default=None, metavar="N", help=f"torch threads (default {DEFAULT_THREADS})")
    e.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                   help="a progress bar on stderr (default: when stderr is a terminal)")
    e.add_argument("--workers", type=int, default=0, metavar="N",
                   help="processes stepping the batched evaluation (default 0: one per CPU)")
    e.add_argument("--sequential", action="store_true",
                   help="one episode after another (the reference path; the same numbers)")
    envkw.add_argument(e)
    e.set_defaults(func=cmd_evaluate)


def cmd_evaluate(args: argparse.Namespace) -> int:
    if args.checkpoint is not None and args.policy is not None:
        return fail(None, f"evaluate: give a CHECKPOINT or --policy, not both (CHECKPOINT {args.checkpoint} and "
                     f"--policy {args.policy} given)")
    if args.checkpoint is None and args.policy is None:
        return fail(None, "evaluate: give a CHECKPOINT (a policy file or a shipped model's name: uavsim models) "
                     "or --policy pursuit|planner")
    try:
        if args.policy is not None:
            ev = evaluate_scripted(args.policy, scenario=args.scenario, episodes=args.episodes, noise=args.noise,
                                   env_kwargs=envkw.parse(args.env_kwargs), seed=args.seed, out=args.out,
                                   env_id=args.env, progress=sys.stderr.isatty() if args.progress is None
                                   else args.progress, workers=args.workers, sequential=args.sequential,
                                   overwrite=args.overwrite)
        else:
            ev = evaluate_checkpoint(args.checkpoint, scenario=args.scenario, episodes=args.episodes,
                                     noise=args.noise, env_kwargs=envkw.parse(args.env_kwargs),
                                     seed=args.seed, out=args.out, env_id=args.env, threads=args.threads,
                                     progress=sys.stderr.isatty() if args.progress is None else args.progress,
                                     workers=args.workers, sequential=args.sequential, overwrite=args.overwrite)
    except ValueError as exc:
        return fail(None, str(exc))
    print(f"{ev.algo} on {ev.label}, {args.episodes} episodes, deterministic policy: "
          f"{format_rates(ev.result.capture_rate, ev.result.tracking_rate)}")
    print(format_table(ev.result))
    print(f"written {ev.out}", file=sys.stderr)
    return 0
