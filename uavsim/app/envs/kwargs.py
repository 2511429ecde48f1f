"""Env settings on the command line, RL Zoo style: ``--env-kwargs capture_radius=3 detect_walls=true``.

``add_argument(parser)`` adds the flag; ``parse(items)`` turns its ``KEY=VALUE`` items into
flat overrides (``uavsim.params.OVERRIDES`` names), each value read as JSON (``true``, ``3``,
``[1, 2]``; anything that is not JSON is a string) and validated as a map file's field is:
``--env-kwargs capture_radius: must be > 0, got -1``, an unknown key with "did you mean".
``merge(parsed, noise=args.noise, ...)`` merges them with the command's own flags (``--noise``, ``--max-steps``) for
``uavsim.app.envs.choose_env``, so a run records them (``run_record``'s ``env_settings``).
"""
from __future__ import annotations

import argparse
import json
from typing import Any

from agents.config import parse_key_value

FLAG = "--env-kwargs"


def add_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(FLAG, nargs="+", action="extend", default=[], metavar="KEY=VALUE", dest="env_kwargs",
                        help="env settings over the map's own, e.g. --env-kwargs capture_radius=3 detect_walls=true "
                             "(names as gym.make takes them: capture_radius, detect_walls, k_T, n_rays, ...; "
                             "values as JSON)")


def parse(items: list[str] | tuple[str, ...] | None) -> dict[str, Any]:
    """``["capture_radius=3", "detect_walls=true"]`` -> ``{"capture_radius": 3, "detect_walls": True}``,
    each checked like the map file field it overrides; ``ValueError`` naming ``--env-kwargs KEY``."""
    from uavsim.scenario import ScenarioError
    from uavsim.scenario.overrides import apply_overrides

    out: dict[str, Any] = {}
    for item in items or ():
        # a bare word is a string; apply_overrides says if a string is wrong here
        key, value = parse_key_value(item, f"{FLAG} {item}: expected KEY=VALUE, e.g. capture_radius=3")
        try:
            apply_overrides({}, {key: value})
        except ScenarioError as exc:
            raise ValueError(f"{FLAG} {exc.path or key}: {exc.problem}") from None
        if key in out and out[key] != value:
            raise ValueError(f"{FLAG} {key}: given twice ({json.dumps(out[key])} and {json.dumps(value)})")
        out[key] = value
    return out


def merge(env_kwargs: dict[str, Any] | None = None, **flags: Any) -> dict[str, Any]:
    """The env settings of a command: ``env_kwargs`` (``parse``'s result) and its own flags
    (``noise=args.noise``, ...; None = not given). A setting given both ways must agree."""
    from uavsim.app import envs

    merged = dict(env_kwargs or {})
    for key, value in flags.items():
        if value is None:
            continue
        if key in merged and merged[key] != value:
            flag = ("--no-" if value is False else "--") + key.replace("_", "-")
            raise ValueError(f"{FLAG} {key}={json.dumps(merged[key])}: {flag} says otherwise; give one of them")
        merged[key] = value
    return envs.env_settings(**merged)
