"""``uavsim scenario check FILE...``: validate scenario JSON files, one line per file.

Prints ``OK  path (name: N obstacles)`` or ``ERROR path: message`` and exits 1 if any file has
an error. Imports only the scenario loader (numpy, jsonschema), and only when the command runs.
"""
from __future__ import annotations

import argparse


def register(groups) -> None:
    """Add ``check`` to the ``uavsim scenario`` subcommands."""
    check = groups.scenario().add_parser(
        "check",
        help="validate scenario JSON files",
        description="Validate scenario files (or bundled names such as 'simple') against the scenario format "
        "and the checks the simulator makes at load time; exit 1 if any has an error.",
    )
    check.add_argument("files", nargs="+", metavar="FILE", help="scenario .json file or bundled scenario name")
    check.set_defaults(func=run_check)


def run_check(args: argparse.Namespace) -> int:
    from uavsim.scenario import ScenarioError, load_scenario

    failed = False
    for file in args.files:
        try:
            scenario = load_scenario(file)
        except ScenarioError as exc:
            failed = True
            detail = ": ".join(part for part in (exc.path, exc.problem) if part)
            print(f"ERROR {file}: {detail}", flush=True)
            continue
        print(f"OK  {file} ({scenario.name}: {_describe_obstacles(scenario)})", flush=True)
    return 1 if failed else 0


def _describe_obstacles(scenario) -> str:
    gen = scenario.generator
    if gen is not None and gen.per_episode:
        return f"{gen.count} obstacles drawn per episode"
    n = len(scenario.obstacles)
    return f"{n} obstacle{'' if n == 1 else 's'}"
