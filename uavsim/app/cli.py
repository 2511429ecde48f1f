"""The ``uavsim`` command line: the dispatcher.

Each group of subcommands lives in its own module exposing ``register(groups)``, which adds its
parsers and sets ``func`` (a callable ``args -> int`` exit code) on each. Those modules import
heavy libraries (torch, pygame, matplotlib) and ``agents`` inside the functions, so that
``uavsim --help`` and ``uavsim scenario check`` stay fast and torch-free.
"""
from __future__ import annotations

import argparse
import importlib
import sys

# what each provides; every one has register(groups). A tuple lists where a module may live:
# the first that imports is used (a module moving between packages stays registered once).
_COMMAND_MODULES = (
    ("uavsim.app.scenario_cmd",),  # scenario check
    ("uavsim.app.train_cmd",),  # train, evaluate
    ("uavsim.app.record_cmd",),  # record, plot, scenario preview
    ("uavsim.app.watch_cmd",),  # watch (a live window)
    ("uavsim.app.edit_cmd",),  # edit (the map editor)
    ("uavsim.app.models",),  # models (the shipped agents, by name)
    ("uavsim.app.export_cmd",),  # export (ONNX, Stable-Baselines3 zip)
    ("uavsim.app.demo_cmd",),  # demo (the README's main job)
    ("uavsim.app.sweep_cmd",),  # sweep (hyperparameter sweeps, their aggregate statistics)
    ("uavsim.app.maps_cmd",),  # maps benchmark
)


_EXTRAS = {"torch": "train", "tqdm": "train", "tensorboard": "train", "filelock": "train",
           "pygame": "render", "imageio": "render", "PIL": "render", "matplotlib": "render",
           "mpl_toolkits": "render", "ray": "sweep", "rliable": "sweep", "pandas": "sweep", "scipy": "sweep"}
"""The extra (pyproject.toml) that provides a module a command may import."""


class _Groups:
    """Holds the subparsers object and the nested ``scenario`` group shared by two modules."""

    def __init__(self, subparsers: argparse._SubParsersAction) -> None:
        self.subparsers = subparsers
        self._scenario: argparse._SubParsersAction | None = None

    def add_parser(self, *args, **kwargs) -> argparse.ArgumentParser:
        return self.subparsers.add_parser(*args, **kwargs)

    def scenario(self) -> argparse._SubParsersAction:
        """The ``uavsim scenario <verb>`` subparsers (created on first use)."""
        if self._scenario is None:
            p = self.subparsers.add_parser("scenario", help="check or preview scenario JSON files")
            self._scenario = p.add_subparsers(dest="scenario_command", metavar="VERB", required=True)
        return self._scenario


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="uavsim",
        description="UAV pursuit with obstacle avoidance: simulate, train (TD3/MPTD3), evaluate, record.",
    )
    from uavsim import __version__

    parser.add_argument("--version", action="version", version=f"uavsim {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    groups = _Groups(sub)
    for places in _COMMAND_MODULES:
        module = _first_importable(places)
        if module is not None:
            module.register(groups)
    return parser


def _first_importable(names: tuple[str, ...]):
    for name in names:
        try:
            return importlib.import_module(name)
        except ModuleNotFoundError as exc:  # not (or no longer) at this place
            if exc.name != name:
                raise
    return None


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except ModuleNotFoundError as exc:  # an install without the extra this command needs
        extra = _EXTRAS.get((exc.name or "").split(".")[0])
        if extra is None:
            raise
        print(f"uavsim {args.command}: error: needs {exc.name}, which is not installed: "
              f"pip install 'uavsim[{extra}]' (or bash tools/setup.sh for everything)", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
