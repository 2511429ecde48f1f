"""``uavsim scenario check FILE...``: validate scenario JSON files, one line per file.

Prints ``OK  path (name: N obstacles)`` or ``ERROR path: message`` and exits 1 if any file has
an error. Besides the load-time checks it samples episodes' obstacle layouts and spawns as the
env draws them at reset (``--episodes``, default 200; it stops early after 20 failures), and
reports the estimated failure rate of a per-episode generator: any failure is an error, since a
training run stops at its first failed reset. Imports only the scenario loader (numpy, jsonschema), and only when the command runs.
"""
from __future__ import annotations

import argparse

CHECK_EPISODES = 200
"""Resets sampled per file by default to estimate a failure rate."""


def register(groups) -> None:
    """Add ``check`` to the ``uavsim scenario`` subcommands."""
    check = groups.scenario().add_parser(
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


def _episodes(text: str) -> int:
    value = int(text)
    if not 0 <= value <= 100_000:
        raise argparse.ArgumentTypeError(f"must be between 0 and 100000, got {value}")
    return value


def run_check(args: argparse.Namespace) -> int:
    from uavsim.scenario import ScenarioError, load_scenario

    failed = False
    for file in args.files:
        try:
            scenario = load_scenario(file)
            sampled = _sample(scenario, args.episodes)
        except ScenarioError as exc:
            failed = True
            detail = ": ".join(part for part in (exc.path, exc.problem) if part)
            print(f"ERROR {file}: {detail}", flush=True)
            continue
        print(f"OK  {file} ({scenario.name}: {_describe_obstacles(scenario)}{sampled})", flush=True)
    return 1 if failed else 0


def _sample(scenario, episodes: int) -> str:
    """Sample resets; raise ``ScenarioError`` if any fails, else the OK line's note (per-episode only)."""
    from uavsim.scenario import ScenarioError
    from uavsim.scenario.sampling import trial_episodes

    from uavsim.scenario import varies_per_episode

    per_episode = varies_per_episode(scenario)
    random_spawns = scenario.pursuer.spawn is None or scenario.evader.spawn is None
    if episodes == 0 or not (per_episode or random_spawns):
        return ""
    report = trial_episodes(scenario, episodes)
    if report.failures:
        raise ScenarioError(
            "", report.path,
            f"{report.failures} of {report.episodes} sampled episodes failed (estimated failure rate "
            f"{100 * report.rate:.3g}%; a training run stops at its first failed reset); first: {report.problem}",
        )
    return f"; 0 of {report.episodes} sampled episodes failed" if per_episode else ""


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
