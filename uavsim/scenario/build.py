"""Validated JSON document <-> frozen ``params.Scenario``: building the dataclasses and the reverse."""
from __future__ import annotations

import dataclasses
import hashlib
import json
from typing import Any, Mapping

from uavsim import params as P
from uavsim.geometry import obstacles_array

from .checks import check_obstacles_inside, check_ranges, check_spawns, draw_for_check

SECTIONS: dict[str, type] = {
    "arena": P.ArenaParams,
    "pursuer": P.PursuerParams,
    "evader": P.EvaderParams,
    "lidar": P.LidarParams,
    "reward": P.RewardParams,
    "episode": P.EpisodeParams,
}

_CASTS = {"float": float, "int": int, "bool": bool, "str": str}


def build(data: dict, label: str, origin: str | None) -> P.Scenario:
    """A schema-valid document -> ``Scenario``, after the checks a schema cannot make."""
    arena = _section(P.ArenaParams, data.get("arena", {}))
    generator = None
    if "obstacle_generator" in data:
        generator = _section(P.ObstacleGenerator, data["obstacle_generator"])
    obstacles = tuple(_section(P.Obstacle, o) for o in data.get("obstacles", []))
    layouts = tuple(
        P.ObstacleLayout(str(m.get("name", "")), tuple(_section(P.Obstacle, o) for o in m.get("obstacles", [])))
        for m in data.get("obstacle_layouts", [])
    )
    scenario = P.Scenario(
        name=data.get("name", P.Scenario.name),
        description=data.get("description", P.Scenario.description),
        arena=arena,
        obstacles=obstacles,
        generator=generator,
        layouts=layouts,
        pursuer=_section(P.PursuerParams, data.get("pursuer", {})),
        evader=_section(P.EvaderParams, data.get("evader", {})),
        lidar=_section(P.LidarParams, data.get("lidar", {})),
        reward=_section(P.RewardParams, data.get("reward", {})),
        episode=_section(P.EpisodeParams, data.get("episode", {})),
        guide=None if data.get("guide") is None else _section(P.GuideParams, data["guide"]),
        source=origin,
    )
    check_ranges(scenario, label)
    check_obstacles_inside(obstacles_array(scenario), arena, label)
    for i, layout in enumerate(layouts):
        check_obstacles_inside(obstacles_array(layout.obstacles), arena, label, f"obstacle_layouts[{i}].obstacles")
    if generator is not None and not generator.per_episode:
        layout = draw_for_check(generator, arena, generator.seed, label)
        scenario = dataclasses.replace(scenario, obstacles=tuple(P.Obstacle(*map(float, row)) for row in layout))
    check_spawns(scenario, label)
    return scenario


def _section(cls: type, values: Mapping[str, Any]):
    """Build a params dataclass from validated JSON values (ints -> floats where declared)."""
    kwargs = {}
    for f in dataclasses.fields(cls):
        if f.name not in values:
            continue
        value = values[f.name]
        if f.name == "spawn":
            spawn_cls = P.PursuerSpawn if cls is P.PursuerParams else P.EvaderSpawn
            value = None if value is None else _section(spawn_cls, value)
        elif value is not None:
            value = _CASTS[str(f.type).split(" ")[0]](value)
        kwargs[f.name] = value
    return cls(**kwargs)


def scenario_to_dict(scenario: P.Scenario) -> dict[str, Any]:
    """A JSON-able dict in the scenario file layout; ``load_scenario`` of it gives the scenario
    back (with ``source`` None). A generator is stored as ``obstacle_generator`` (its fixed
    layout is redrawn identically from the seed), otherwise the obstacles are listed."""
    out: dict[str, Any] = {"name": scenario.name, "description": scenario.description}
    out["arena"] = dataclasses.asdict(scenario.arena)
    if scenario.generator is not None:
        gen = dataclasses.asdict(scenario.generator)
        if gen["count_max"] is None:  # absent, as in files without it (and their hashes)
            del gen["count_max"]
        out["obstacle_generator"] = gen
    elif scenario.layouts:
        out["obstacle_layouts"] = [{"name": m.name, "obstacles": [dataclasses.asdict(o) for o in m.obstacles]}
                                   for m in scenario.layouts]
    else:
        out["obstacles"] = [dataclasses.asdict(o) for o in scenario.obstacles]
    for name in ("pursuer", "evader", "lidar", "reward", "episode"):
        out[name] = dataclasses.asdict(getattr(scenario, name))
    if scenario.guide is not None:  # absent otherwise, as in files without it (and their hashes)
        out["guide"] = dataclasses.asdict(scenario.guide)
    return out


def scenario_hash(scenario: P.Scenario) -> str:
    """sha256 hex digest of the scenario's content: the canonical JSON of ``scenario_to_dict``
    (keys sorted, no whitespace, integers below 2^53 written as floats, so ``300`` and ``300.0`` agree),
    the same in every process whatever order its keys were written in. ``source`` is not content."""
    text = json.dumps(_canonical(scenario_to_dict(scenario)), sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode("ascii")).hexdigest()


def _canonical(value: Any) -> Any:
    if isinstance(value, dict):
        return {key: _canonical(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [_canonical(item) for item in value]
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) < 2 ** 53:
        return float(value)  # exact; larger ints (a seed) stay ints, as floats they could collide
    return value
