"""``uavsim scenario check FILE...`` validates scenario JSON files; ``uavsim scenario preview FILE`` draws one.

Prints ``OK  path (name: N obstacles)`` or ``ERROR path: message`` for each file, then one
indented line for each further finding: ``  also: ...`` (another error) and ``  warning: ...``
(overlapping circles, which the simulator accepts), and exits 1 if any file has an error. The
findings are ``uavsim.scenario.mapcheck.check_map``'s, the ones the map editor shows too. Besides
the load-time checks it samples episodes' obstacle layouts and spawns as the env draws them at
reset (``--episodes``, default 200; it stops early after 20 failures), and reports the estimated
failure rate of a per-episode generator: any failure is an error, since a training run stops at
its first failed reset. Imports only the scenario loader (numpy, jsonschema), and only when the
command runs.
"""
from __future__ import annotations

import argparse
from pathlib import Path

from uavsim.app.commands import fail

CHECK_EPISODES = 200
"""Resets sampled per file by default to estimate a failure rate (``mapcheck.CHECK_EPISODES``)."""


def register(groups) -> None:
    """Add ``check`` to the ``uavsim scenario`` subcommands."""
    p = groups.add_parser("scenario", help="check or preview scenario JSON files")
    verbs = p.add_subparsers(dest="scenario_command", metavar="VERB", required=True)
    check = verbs.add_parser(
        "check",
        help="validate scenario JSON files",
        description="Validate scenario files (or bundled names such as 'simple') against the scenario format "
        "and the checks the simulator makes at load time, then sample episodes' obstacle layouts and spawns as "
        "resets draw them; exit 1 if any has an error or a sampled reset fails.",
    )
    check.add_argument("files", nargs="+", metavar="FILE", help="scenario .json file or bundled scenario name")
    check.add_argument("--episodes", type=_episodes, default=CHECK_EPISODES, metavar="N",
                       help=f"resets to sample per file (default {CHECK_EPISODES}; 0 skips sampling)")
    check.set_defaults(func=run_check)

    p = verbs.add_parser(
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


def _episodes(text: str) -> int:
    value = int(text)
    if not 0 <= value <= 100_000:
        raise argparse.ArgumentTypeError(f"must be between 0 and 100000, got {value}")
    return value


def run_check(args: argparse.Namespace) -> int:
    from uavsim.scenario.mapcheck import check_map

    failed = False
    for file in args.files:
        result = check_map(file, args.episodes)
        errors = result.errors
        if errors:
            failed = True
            print(f"ERROR {file}: {errors[0]}", flush=True)
        else:
            print(f"OK  {file} ({result.scenario.name}: {_describe_obstacles(result.scenario)}"
                  f"{_sampled_note(result)})", flush=True)
        for finding in errors[1:]:
            print(f"  also: {finding}", flush=True)
        for finding in result.warnings:
            print(f"  warning: {finding}", flush=True)
    return 1 if failed else 0


def _sampled_note(result) -> str:
    """The OK line's note on the sampled resets (for per-episode layouts, where it estimates a rate)."""
    from uavsim.scenario import varies_per_episode

    if result.trials is None or not varies_per_episode(result.scenario):
        return ""
    return f"; 0 of {result.trials.episodes} sampled episodes failed"


def _describe_obstacles(scenario) -> str:
    if scenario.layouts:
        sizes = sorted(len(m.obstacles) for m in scenario.layouts)
        span = f"{sizes[0]}" if sizes[0] == sizes[-1] else f"{sizes[0]}-{sizes[-1]}"
        return f"a family of {len(sizes)} maps of {span} obstacles, one per episode"
    gen = scenario.generator
    if gen is not None and gen.per_episode:
        count = gen.count if gen.count_max is None else f"{gen.count}-{gen.count_max}"
        return f"{count} obstacles drawn per episode"
    n = len(scenario.obstacles)
    return f"{n} obstacle{'' if n == 1 else 's'}"


def cmd_preview(args: argparse.Namespace) -> int:
    import numpy as np

    from uavsim.app.plots.curves import preview_scenario
    from uavsim.scenario import load_scenario

    try:
        scenario = load_scenario(args.file)
    except (ValueError, OSError) as exc:
        return fail("scenario preview", str(exc))
    obstacles, note = None, None
    from uavsim.scenario import varies_per_episode

    if varies_per_episode(scenario):
        from uavsim.scenario import episode_obstacles

        obstacles = episode_obstacles(scenario, np.random.default_rng(args.seed))
        note = f"one sample layout (seed {args.seed}): obstacles are redrawn every episode"
    try:
        preview_scenario(scenario, args.out, size=args.size, obstacles=obstacles, note=note)
    except ValueError as exc:
        return fail("scenario preview", str(exc))
    n = len(obstacles) if obstacles is not None else len(scenario.obstacles)
    print(f"{scenario.name}: {n} obstacles -> {args.out}" + (f" ({note})" if note else ""))
    return 0
