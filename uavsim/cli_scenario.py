"""Moved to ``uavsim.app.scenario_cmd``; this re-export keeps the old import path working until
the dispatcher points there."""
from uavsim.app.scenario_cmd import register, run_check  # noqa: F401
