"""A map family from several map files: one scenario whose ``obstacle_layouts`` are the files'
obstacles, every other field shared (``uavsim train --scenario a.json b.json``)."""
from __future__ import annotations

from pathlib import Path
from typing import Any, Sequence

from .build import scenario_to_dict
from .errors import ScenarioError

OWN_FIELDS = ("name", "description", "obstacles", "obstacle_generator", "obstacle_layouts")
"""What each map of a family keeps for itself; every other field must agree across the maps."""
MAX_MAPS = 1000


def family_document(sources: Sequence[Any]) -> dict[str, Any]:
    """The scenario document of a family of ``sources`` (names, paths, dicts, Scenarios).

    Each map is loaded (and checked) on its own first. Its obstacles become one layout; a map
    with a fixed generator contributes its drawn layout, a per-episode generator or a family
    is refused. All other fields (arena, pursuer, evader, lidar, reward, episode) must be equal
    to the first map's: a family shares one observation and one reward. Errors name the map and
    the field.
    """
    from . import load_scenario

    if not sources:
        raise ScenarioError("--scenario", "", "a map family needs at least one map")
    if len(sources) > MAX_MAPS:
        raise ScenarioError("--scenario", "", f"a map family takes at most {MAX_MAPS} maps, got {len(sources)}")
    layouts, shared, first_label, names = [], None, "", []
    for source in sources:
        scenario = load_scenario(source)
        label = scenario.source or scenario.name
        if scenario.layouts or (scenario.generator is not None and scenario.generator.per_episode):
            path = "obstacle_layouts" if scenario.layouts else "obstacle_generator.per_episode"
            raise ScenarioError(label, path, "a map of a family must have fixed obstacles (this one already varies "
                                             "per episode); give its maps one by one, or train on it alone")
        doc = scenario_to_dict(scenario)
        rest = {k: v for k, v in doc.items() if k not in OWN_FIELDS}
        if shared is None:
            shared, first_label = rest, label
        else:
            diffs = _differences(shared, rest)
            if diffs:
                raise ScenarioError(label, diffs[0][0], f"is {diffs[0][2]!r} here but {diffs[0][1]!r} in {first_label}; "
                                    "the maps of a family may differ only in their obstacles")
        name = scenario.name if scenario.name != "unnamed" else Path(str(label)).stem
        names.append(name)
        layouts.append({"name": name, "obstacles": [{"x": o.x, "y": o.y, "radius": o.radius} for o in scenario.obstacles]})
    shown = ", ".join(names[:4]) + (f" and {len(names) - 4} more" if len(names) > 4 else "")
    return {"name": _family_name(names), "description": f"A family of {len(names)} maps, one drawn per episode: {shown}.",
            **shared, "obstacle_layouts": layouts}


def _family_name(names: list[str]) -> str:
    if len(names) <= 3:
        return "+".join(names)
    return f"{names[0]}+{len(names) - 1}-more"


def _differences(a: dict, b: dict, prefix: str = "") -> list[tuple[str, Any, Any]]:
    out = []
    for key in sorted(set(a) | set(b)):
        va, vb = a.get(key), b.get(key)
        if isinstance(va, dict) and isinstance(vb, dict):
            out += _differences(va, vb, f"{prefix}{key}.")
        elif va != vb:
            out.append((f"{prefix}{key}", va, vb))
    return out
