"""``uavsim sweep``: run a sweep file on Ray Tune, resume it, report it across seeds.

    uavsim sweep SWEEP.json                 # every trial, locally (1 CPU each, all cores)
    uavsim sweep SWEEP.json --address auto  # on a running Ray cluster
    uavsim sweep --resume runs/sweeps/NAME  # after any interruption
    uavsim sweep --report runs/sweeps/NAME  # IQM / mean with 95 % CIs, P(X > Y), curves
    uavsim sweep --check SWEEP.json         # validate and list the trials, run nothing
    uavsim sweep --ship runs/sweeps/NAME/TRIAL --out models/AGENT   # a finished trial as a named agent

Ray, rliable and torch are imported inside the command function only.
"""
from __future__ import annotations

import argparse
import sys

from uavsim.app.commands import fail
from uavsim.app.stats.runs import DEFAULT_REPS


def register(groups) -> None:
    p = groups.add_parser(
        "sweep", help="run a grid of training runs on Ray Tune; resume it; report it across seeds",
        description="Run every trial of SWEEP.json (a grid of algo, seed, scenario, agent and env settings and "
                    "a budget of episodes; see docs/SWEEPS.md) as ordinary training runs under runs/sweeps/NAME/, "
                    "scheduled by Ray Tune (pip install -e .[sweep]). --resume continues an interrupted sweep; "
                    "--report aggregates run folders across seeds with rliable.")
    p.add_argument("sweep", nargs="?", metavar="SWEEP.json", help="the sweep file to run")
    p.add_argument("--resume", metavar="DIR", help="continue the sweep in DIR (runs/sweeps/NAME)")
    p.add_argument("--report", nargs="+", metavar="DIR",
                   help="aggregate the run folders in DIR... (sweep folders or run folders) across seeds")
    p.add_argument("--ship", metavar="TRIAL_DIR",
                   help="write a finished trial's actor and a model card (its arm across seeds) to --out DIR")
    p.add_argument("--check", action="store_true", help="validate SWEEP.json and list its trials; run nothing")
    p.add_argument("--root", default="runs/sweeps", metavar="DIR", help="where sweep folders go (default runs/sweeps)")
    p.add_argument("--address", default=None, metavar="ADDR",
                   help="an existing Ray cluster (e.g. auto, or ray://HEAD:10001); default: start Ray here")
    p.add_argument("--num-cpus", type=int, default=None, metavar="N", help="CPUs of the local Ray (default: all cores)")
    p.add_argument("--cpus-per-trial", type=float, default=None, metavar="N",
                   help="CPUs (and torch threads) per trial (default: the file's resources, else 1)")
    p.add_argument("--max-concurrent", type=int, default=None, metavar="N",
                   help="at most N trials at once (default: as many as the CPUs allow)")
    p.add_argument("--only", nargs="+", default=None, metavar="TRIAL",
                   help="run (or resume) only these trials, e.g. --only mptd3-value-s0 td3-s0 (names: --check)")
    p.add_argument("--quiet", action="store_true", help="no Tune progress output")
    p.add_argument("--out", default=None, metavar="DIR", help="--report: output folder (default DIR/report); --ship: the agent's folder, e.g. models/NAME")
    p.add_argument("--reps", type=int, default=DEFAULT_REPS, metavar="N",
                   help=f"--report: bootstrap replications (default {DEFAULT_REPS}; >= 2000 for reports)")
    p.add_argument("--window", type=int, default=100, metavar="K",
                   help="--report: learning curves' trailing success window in episodes (default 100)")
    p.set_defaults(func=cmd_sweep)


def cmd_sweep(args: argparse.Namespace) -> int:
    chosen = [name for name, value in (("SWEEP.json", args.sweep), ("--resume", args.resume),
                                       ("--report", args.report), ("--ship", args.ship)) if value]
    if len(chosen) != 1:
        return fail(None, "give exactly one of SWEEP.json, --resume DIR, --report DIR..., --ship TRIAL_DIR"
                     + (f" (got {' and '.join(chosen)})" if chosen else ""))
    if args.ship and not args.out:
        return fail(None, "--ship: needs --out DIR, the agent's folder (e.g. --out models/mptd3-simple)")
    if args.check and not args.sweep:
        return fail(None, "--check: needs SWEEP.json")
    for flag, value in (("--num-cpus", args.num_cpus), ("--cpus-per-trial", args.cpus_per_trial),
                        ("--max-concurrent", args.max_concurrent), ("--reps", args.reps), ("--window", args.window)):
        if value is not None and value <= 0:
            return fail(None, f"{flag}: must be > 0, got {value}")
    try:
        if args.report:
            return _report(args)
        if args.ship:
            from uavsim.app.sweep.ship import ship

            out = ship(args.ship, args.out, reps=args.reps)
            print(f"shipped {args.ship} as {out}/actor.pt with {out}/MODEL_CARD.md "
                  f"(use it by name if {out.parent} is a model folder: uavsim evaluate {out.name})", file=sys.stderr)
            return 0
        from uavsim.app import sweep as sw

        if args.check:
            s = sw.load_sweep(args.sweep)
            print(f"{args.sweep}: sweep {s.name!r}, {len(s.trials)} trials of {s.episodes} episodes "
                  f"-> {sw.sweep_dir_for(s, args.root)}")
            for t in s.trials:
                print(f"  {t.name}")
            return 0
        _need_ray()
        kwargs = dict(address=args.address, num_cpus=args.num_cpus, cpus_per_trial=args.cpus_per_trial,
                      max_concurrent=args.max_concurrent, verbose=0 if args.quiet else 1, only=args.only)
        if args.resume:
            out = sw.resume_sweep(args.resume, **kwargs)
        else:
            out = sw.run_sweep(args.sweep, root=args.root, **kwargs)
    except ValueError as exc:  # SweepError, ScenarioError, config errors
        return fail(None, str(exc))
    rows = sw.summary_rows(out)
    done = sum(r["status"] == "done" for r in rows)
    print(f"{done} of {len(rows)} trials done; summary {out / sw.SUMMARY_MD}", file=sys.stderr)
    if args.only:
        chosen = [r for r in rows if r["trial"] in set(args.only)]
        print(f"{sum(r['status'] == 'done' for r in chosen)} of the {len(chosen)} chosen trials done", file=sys.stderr)
        if any(r["status"] != "done" for r in chosen):
            print(f"resume with: uavsim sweep --resume {out} --only {' '.join(args.only)}", file=sys.stderr)
            return 1
        return 0
    if done < len(rows):
        print(f"resume with: uavsim sweep --resume {out}", file=sys.stderr)
        return 1
    return 0


def _need_ray() -> None:
    try:
        import ray  # noqa: F401
        from ray import tune  # noqa: F401
    except ImportError as exc:
        raise ValueError(f"Ray Tune is not installed ({exc}); install the extra: pip install -e .[sweep]") from None


def _report(args: argparse.Namespace) -> int:
    from uavsim.app.stats.report import sweep_report

    out = sweep_report(args.report, args.out, reps=args.reps, window=args.window)
    print((out / "report.md").read_text())
    print(f"written {out}/report.md, stats.json and figures", file=sys.stderr)
    return 0
