"""``load_scenario``: a source (a bundled name, a file, a dict, a ``Scenario``) -> a checked
``Scenario``; and a map family from several sources (``family_document``): one scenario whose
``obstacle_layouts`` are the maps' obstacles, every other field shared (``uavsim train --scenario
a.json b.json``). One module, as each loads through the other (each map of a family is loaded
on its own first).
"""
from __future__ import annotations

from pathlib import Path
from typing import Any, Sequence

from uavsim import params as P

from .build import build, scenario_to_dict
from .errors import ScenarioError
from .messages import check_document
from .overrides import apply_overrides, call_label
from .reading import read_source

OWN_FIELDS = ("name", "description", "obstacles", "obstacle_generator", "obstacle_layouts")
"""What each map of a family keeps for itself; every other field must agree across the maps."""
MAX_MAPS = 1000


def load_scenario(source: Any = "simple", **overrides: Any) -> P.Scenario:
    """Load, validate and build a scenario.

    ``source`` is a bundled name (``"simple"``, ``"complex"``, ``"generated-1000"``), a path to
    a JSON file, a dict in the JSON layout, or a ``Scenario`` (re-validated, then overridden);
    a list of those is a map family (``family_document``: one layout drawn per episode).
    ``overrides`` are the flat names of ``uavsim.params.OVERRIDES`` (``capture_radius=3``,
    ``noise=True``...) plus ``obstacles`` (list of ``(x, y, r)``, dicts or an (N, 3) array),
    ``generator`` (dict as the JSON ``obstacle_generator``, or None), ``pursuer_spawn`` and
    ``evader_spawn`` (dicts as in the JSON, or None to randomise). ``obstacles`` replaces a
    generator and ``generator`` replaces fixed obstacles.

    Raises ``ScenarioError`` (a ``ValueError``) naming the source, the JSON path (or the
    keyword) and the problem.
    """
    if isinstance(source, (list, tuple)):  # several maps: a family, one layout per episode
        source = family_document(source) if len(source) != 1 else source[0]
    data, label, origin = read_source(source)
    check_document(data, label)
    if overrides:
        data = apply_overrides(data, overrides)
        label = f"{label} with {call_label(overrides)}"
    return build(data, label, origin)


def family_document(sources: Sequence[Any]) -> dict[str, Any]:
    """The scenario document of a family of ``sources`` (names, paths, dicts, Scenarios).

    Each map is loaded (and checked) on its own first. Its obstacles become one layout; a map
    with a fixed generator contributes its drawn layout, a per-episode generator or a family
    is refused. All other fields (arena, pursuer, evader, lidar, reward, episode) must be equal
    to the first map's: a family shares one observation and one reward. Errors name the map and
    the field.
    """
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
