"""``uavsim demo``: the README's main job.

Evaluates the shipped, pretrained MPTD3 pursuer (``models/mptd3-simple/actor.pt``, trained on
the simple map only) on the denser complex map, prints the outcome rates, and records one
tracking flight as a GIF plus a PNG of its whole path. It does what these two commands
do (calling the functions behind them)::

    uavsim evaluate models/mptd3-simple/actor.pt --scenario complex --episodes 1000
    uavsim record models/mptd3-simple/actor.pt --scenario complex --out demo/flight-complex.gif
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
DEFAULT_MODEL = ROOT / "models" / "mptd3-simple" / "actor.pt"


def register(groups) -> None:
    p = groups.add_parser(
        "demo", help="evaluate the shipped MPTD3 agent on the complex map and record a GIF",
        description="Evaluate a pretrained pursuer (default: the shipped MPTD3 agent, trained on the "
                    "simple map) on a scenario it never saw in training, then record one flight.")
    p.add_argument("--model", type=Path, default=DEFAULT_MODEL,
                   help="actor or checkpoint file (default: models/mptd3-simple/actor.pt)")
    p.add_argument("--scenario", default="complex", help="scenario to fly in (default complex)")
    p.add_argument("--episodes", type=int, default=1000, help="evaluation episodes (default 1000, as the paper)")
    p.add_argument("--seed", type=int, default=12345, help="seed of the first evaluation episode (default 12345)")
    p.add_argument("--noise", action="store_true", help="lidar noise on (Sec. 5.2)")
    p.add_argument("--out", type=Path, default=Path("demo/flight-complex.gif"),
                   help="GIF or MP4 of one flight (default demo/flight-complex.gif)")
    p.add_argument("--record-seed", type=int, default=7,
                   help="seed of the first of the 3 recorded flights (default 7)")
    p.set_defaults(func=cmd_demo)


def cmd_demo(args: argparse.Namespace) -> int:
    from uavsim.app.evaluation import format_table
    from uavsim.app.record_cmd import record
    from uavsim.app.train_cmd import evaluate_checkpoint

    if not args.model.exists():
        print(f"uavsim demo: error: --model {args.model}: no such file. Train one with\n"
              f"  uavsim train --algo mptd3 --scenario simple --out runs/mptd3\n"
              f"and pass --model runs/mptd3/checkpoint.pt", file=sys.stderr)
        return 2
    args.out.parent.mkdir(parents=True, exist_ok=True)
    result_json = args.out.with_name(args.out.stem + "-evaluation.json")
    noise = True if args.noise else None
    try:
        ev = evaluate_checkpoint(args.model, scenario=args.scenario, episodes=args.episodes, seed=args.seed,
                                 out=result_json, progress=True, noise=noise)
        print(f"{ev.algo} on {ev.label}, {args.episodes} episodes, deterministic policy")
        print(format_table(ev.result))
        rec = record(args.model, scenario=args.scenario, out=args.out, episodes=3, seed=args.record_seed,
                     size=480, noise=noise)
    except (ValueError, OSError) as exc:
        print(f"uavsim demo: error: {exc}", file=sys.stderr)
        return 2
    for ep, outcome, steps, total in rec.episodes:
        print(f"  flight {ep}: {outcome} after {steps} steps, return {total:.2f}")
    print(f"\nsuccess rate on {args.scenario}: {ev.result.success_rate:.1%} over {args.episodes} episodes "
          f"(results: {result_json}); 3 flights: {args.out} (final frames: {args.out.stem}_ep*.png)")
    return 0
