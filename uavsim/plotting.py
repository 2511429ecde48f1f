"""Moved to ``uavsim.app.plotting``; this re-export keeps the old import path working for now."""
from uavsim.app.plotting import *  # noqa: F401,F403
