"""The ``uavsim`` command line: the dispatcher.

Each command lives in its own module of ``uavsim.app.commands`` exposing ``register(subparsers)``, which adds its
parsers and sets ``func`` (a callable ``args -> int`` exit code) on each. Those modules import
heavy libraries (torch, pygame, matplotlib) and ``agents`` inside the functions, so that
``uavsim --help`` and ``uavsim scenario check`` stay fast and torch-free.
"""
from __future__ import annotations

import argparse
import importlib
import sys

COMMAND_MODULES = (
    "uavsim.app.commands.scenario",  # scenario check, scenario preview
    "uavsim.app.commands.train",  # train
    "uavsim.app.commands.evaluate",  # evaluate
    "uavsim.app.commands.record",  # record
    "uavsim.app.commands.plot",  # plot
    "uavsim.app.commands.watch",  # watch (a live window)
    "uavsim.app.commands.edit",  # edit (the map editor)
    "uavsim.app.commands.models",  # models (the shipped agents, by name)
    "uavsim.app.commands.export",  # export (ONNX, Stable-Baselines3 zip)
    "uavsim.app.commands.demo",  # demo (the README's main job)
    "uavsim.app.commands.sweep",  # sweep (hyperparameter sweeps, their aggregate statistics)
    "uavsim.app.commands.maps",  # maps benchmark
)
"""Every command module; each has ``register(subparsers)``, which adds its parser(s) and sets ``func``."""


_EXTRAS = {"torch": "train", "tqdm": "train", "tensorboard": "train", "filelock": "train",
           "pygame": "render", "imageio": "render", "PIL": "render", "matplotlib": "render",
           "mpl_toolkits": "render", "ray": "sweep", "rliable": "sweep", "pandas": "sweep", "scipy": "sweep"}
"""The extra (pyproject.toml) that provides a module a command may import."""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="uavsim",
        description="UAV pursuit with obstacle avoidance: simulate, train (TD3/MPTD3), evaluate, record.",
    )
    from uavsim import __version__

    parser.add_argument("--version", action="version", version=f"uavsim {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return parser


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
