"""``uavsim maps benchmark MODEL...``: the capture rate, the tracking rate (1 - collision - out of
bounds), collision, out of bounds and timeout against obstacle density, on a held-out suite of
generated maps (``uavsim.app.density.suite``).

Writes, under ``--out`` (default ``results/maps-benchmark-HASH/``, HASH: 8 hex digits of the suite,
episodes, episode seeding, env kwargs and models, so another benchmark gets another folder),
``benchmark.json`` (the suite, every layout's result per model, the per-density summary, the
settings each model flew with), ``benchmark.png`` (five panels against density) and
``benchmark.md`` (the tables, also printed), each atomically. A folder holding a benchmark of
other settings, or models the new one would drop, is refused unless ``--overwrite`` (``--merge``
that file to keep its models). ``--merge FILE`` with no MODEL re-renders FILE's results (its
tables, plot and summary by the current code) without flying. ``--list`` prints the suite
without flying. MODEL: a shipped model's name, a policy file, ``pursuit`` (the scripted
chaser) or ``planner`` (the pursuer that knows the map, ``uavsim.planner``: the upper bound,
flown one episode after another whatever ``--workers`` says). The benchmark itself is
``uavsim.app.density.benchmark``; torch, matplotlib and tqdm are imported only when it runs.
"""
from __future__ import annotations

import argparse
import sys

from uavsim.app.commands import fail


def register(groups) -> None:
    p = groups.add_parser("maps", help="benchmarks over generated maps (success against obstacle density)")
    verbs = p.add_subparsers(dest="maps_command", metavar="VERB", required=True)
    b = verbs.add_parser(
        "benchmark",
        help="capture / tracking / collision / out of bounds / timeout rates of models against obstacle density",
        description="Build a held-out suite of generated maps from empty to the densest at which every start "
        "remains feasible (several layouts per density, fixed seeds), fly each MODEL on every map with the lidar "
        "it trained with, and plot the capture rate, the tracking rate (1 - collision - out of bounds) and the "
        "three outcomes behind them against density with 95 % intervals over layouts. "
        "Writes benchmark.json, benchmark.png and benchmark.md under --out.",
    )
    b.add_argument("models", nargs="*", metavar="MODEL",
                   help="shipped model name (see 'uavsim models'), policy file, 'pursuit' (the scripted chaser) or "
                        "'planner' (the pursuer that knows the map: the upper bound)")
    b.add_argument("--list", action="store_true",
                   help="print the suite (densities, counts, seeds) and exit, flying nothing")
    b.add_argument("--episodes", type=_int_in(1, 100_000), default=50, metavar="N",
                   help="episodes per map and model (default 50)")
    b.add_argument("--levels", type=_int_in(2, 100), default=9, metavar="K", help="density levels (default 9)")
    b.add_argument("--layouts", type=_int_in(1, 100), default=5, metavar="L",
                   help="layouts per density level (default 5)")
    b.add_argument("--attempts", type=_int_in(1, 1000), default=10, metavar="A",
                   help="draws per layout slot until a feasible one (default 10)")
    b.add_argument("--radius-min", type=float, default=None, metavar="R", help="smallest circle radius (default 10)")
    b.add_argument("--radius-max", type=float, default=None, metavar="R", help="largest circle radius (default 25)")
    b.add_argument("--max-count", type=_int_in(0, 2000), default=None, metavar="N",
                   help="densest count to try (default: up to the feasibility boundary)")
    b.add_argument("--layout-seed", type=_int_in(0, 2 ** 31), default=None, metavar="S",
                   help="first layout seed (default 10000; the suite's seeds are held out from training)")
    b.add_argument("--episode-seed", type=_int_in(0, 2 ** 31), default=None, metavar="S",
                   help="episode i of layout slot j is reset with S + j * 100000 + i (default 12345)")
    b.add_argument("--out", default=None, metavar="DIR",
                   help="output folder (default results/maps-benchmark-HASH, HASH: 8 hex digits of the suite, "
                        "episodes, episode seed, env kwargs and models)")
    b.add_argument("--overwrite", action="store_true",
                   help="replace a benchmark in --out even when it was made with other settings or holds models "
                        "this run would drop (without it that is refused)")
    b.add_argument("--save-maps", default=None, metavar="DIR",
                   help="also write every map of the suite as a scenario JSON file here (to record a flight on it)")
    b.add_argument("--merge", default=None, metavar="FILE",
                   help="an earlier benchmark.json of the same suite: its models are kept (those named again "
                        "are flown anew) and plotted with these; with no MODEL its results are re-rendered "
                        "(tables, plot, summary) without flying")
    b.add_argument("--reference", default=None, metavar="MODEL",
                   help="the model the paired table compares every other one with, on the same layouts "
                        "(default: the first in the tables); its label as the tables show it")
    b.add_argument("--workers", type=_int_in(0, 256), default=1, metavar="W",
                   help="processes per map's episodes (default 1; 0 = one per CPU; the planner always flies in one)")
    b.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                   help="progress bars on stderr (default: when stderr is a terminal)")
    from uavsim.app.envs import kwargs as envkw

    envkw.add_argument(b)
    b.set_defaults(func=cmd_benchmark)


def _int_in(low: int, high: int):
    def parse(text: str) -> int:
        value = int(text)
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f"must be between {low} and {high}, got {value}")
        return value

    return parse


def _spec(args):
    from uavsim.app.density import suite as density_suite

    kwargs = {"levels": args.levels, "layouts": args.layouts, "attempts": args.attempts, "max_count": args.max_count}
    for key in ("radius_min", "radius_max", "layout_seed"):
        if getattr(args, key) is not None:
            kwargs[key] = getattr(args, key)
    return density_suite.SuiteSpec(**kwargs)


def cmd_benchmark(args: argparse.Namespace) -> int:
    from uavsim.app.density.benchmark import BenchmarkError, run_benchmark
    from uavsim.app.envs import kwargs as envkw

    progress = sys.stderr.isatty() if args.progress is None else args.progress
    if not args.models and not args.list and args.merge is None:
        return fail("maps benchmark", "name at least one MODEL (a shipped name, a policy file, 'pursuit' or 'planner'), or --list, "
                     "or --merge FILE alone to re-render it")
    try:
        spec = _spec(args)
        kwargs = envkw.parse(args.env_kwargs)
    except ValueError as exc:
        return fail("maps benchmark", str(exc))
    try:
        run = run_benchmark(args.models, spec, episodes=args.episodes, env_kwargs=kwargs,
                            episode_seed=args.episode_seed, list_only=args.list, out=args.out,
                            overwrite=args.overwrite, save_maps=args.save_maps, merge=args.merge,
                            reference=args.reference, workers=args.workers, progress=progress,
                            arguments={k: v for k, v in vars(args).items() if k != "func"})
    except BenchmarkError as exc:
        return fail("maps benchmark", str(exc))
    print(run.text, end="", flush=True)
    if run.files:
        print(f"written {', '.join(map(str, run.files))} ({run.wall_s:.1f} s)", file=sys.stderr)
    return 0
