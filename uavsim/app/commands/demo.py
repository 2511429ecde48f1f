"""``uavsim demo``: the README's main job.

Evaluates the shipped, pretrained MPTD3 pursuer ``mptd3-simple`` (the default config: the critic's
gradient clipped by value; trained on the simple map only) on the denser complex map, prints the
outcome rates, and records three consecutive flights as a GIF plus a PNG of each one's whole path.
It does what these two commands do (calling the functions behind them)::

    uavsim evaluate mptd3-simple --scenario complex --episodes 1000
    uavsim record mptd3-simple --scenario complex --episodes 3 --seed 7 --out demo/flight-complex.gif

Like them it flies the agent with the sensor and reward it trained with (``runs.choose_flight_env``).
"""
from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

DEFAULT_MODEL = "mptd3-simple"
"""The agent the demo flies: the paper's setting (``uavsim.app.zoo.catalog.PAPERS``)."""


def register(groups) -> None:
    p = groups.add_parser(
        "demo", help="evaluate the shipped MPTD3 agent on the complex map and record a GIF",
        description="Evaluate a pretrained pursuer (default: the shipped MPTD3 agent mptd3-simple, trained on the "
                    "simple map) on a scenario it never saw in training, then record three flights.")
    p.add_argument("--model", default=DEFAULT_MODEL,
                   help="a shipped agent's name (uavsim models) or an actor or checkpoint file (default mptd3-simple)")
    p.add_argument("--scenario", default="complex", help="scenario to fly in (default complex)")
    p.add_argument("--episodes", type=int, default=1000, help="evaluation episodes (default 1000, as the paper)")
    p.add_argument("--seed", type=int, default=12345, help="seed of the first evaluation episode (default 12345)")
    p.add_argument("--noise", action="store_true", help="lidar noise on (Sec. 5.2)")
    p.add_argument("--out", type=Path, default=Path("demo/flight-complex.gif"),
                   help="GIF or MP4 of one flight (default demo/flight-complex.gif)")
    p.add_argument("--record-seed", type=int, default=7,
                   help="seed of the first of the 3 recorded flights (default 7)")
    p.set_defaults(func=cmd_demo)


def _missing(model: str) -> str | None:
    """The error for a --model that is neither a file nor a model's name (None when it is one)."""
    from uavsim.app.zoo import catalog

    if os.path.lexists(model):
        return None
    if catalog.looks_like_name(model):
        try:
            catalog.resolve(model)
            return None
        except ValueError as exc:
            return f"--model {exc}"
    return (f"--model {model}: no such file. Train one with\n"
            f"  uavsim train --algo mptd3 --scenario simple --out runs/mptd3\n"
            f"and pass --model runs/mptd3/checkpoint.pt")


def cmd_demo(args: argparse.Namespace) -> int:
    from uavsim.app.evaluation.results import format_rates, format_table, rates_of
    from uavsim.app.recording.video import record
    from uavsim.app.evaluation.checkpoint import evaluate_checkpoint

    model = os.fspath(args.model)
    problem = _missing(model)
    if problem is not None:
        print(f"uavsim demo: error: {problem}", file=sys.stderr)
        return 2
    args.out.parent.mkdir(parents=True, exist_ok=True)
    result_json = args.out.with_name(args.out.stem + "-evaluation.json")
    noise = True if args.noise else None
    try:
        ev = evaluate_checkpoint(model, scenario=args.scenario, episodes=args.episodes, seed=args.seed,
                                 out=result_json, progress=True, noise=noise)
        print(f"{model} ({ev.algo.upper()}) on {ev.label}, {args.episodes} episodes, deterministic policy")
        print(format_table(ev.result))
        rec = record(model, scenario=args.scenario, out=args.out, episodes=3, seed=args.record_seed,
                     size=480, noise=noise, announce=False)
    except (ValueError, OSError) as exc:
        print(f"uavsim demo: error: {exc}", file=sys.stderr)
        return 2
    for ep, outcome, steps, total in rec.episodes:
        print(f"  flight {ep} (seed {args.record_seed + ep - 1}): {outcome} after {steps} steps, return {total:.2f}")
    capture, tracking = rates_of(ev.result.to_dict())
    print(f"\n{model} on {ev.label}, {args.episodes} episodes: {format_rates(capture, tracking)} "
          f"(results: {result_json}); 3 flights: {args.out} (final frames: {args.out.stem}_ep*.png)")
    return 0
