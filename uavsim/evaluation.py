"""Moved to ``uavsim.app.evaluation``; this re-export keeps the old import path working for now."""
from uavsim.app.evaluation import *  # noqa: F401,F403
