"""Moved to ``uavsim.app.cli``; this re-export keeps ``from uavsim.cli import main`` working."""
from uavsim.app.cli import build_parser, main

__all__ = ["build_parser", "main"]
