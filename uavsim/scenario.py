"""Scenario loading and validation: JSON file / dict / overrides -> a frozen ``params.Scenario``.

A scenario file has one object per section of ``uavsim.params`` (``arena``, ``pursuer``,
``evader``, ``lidar``, ``reward``, ``episode``) with keys equal to the dataclass field names,
plus ``name``, ``description``, an optional ``$schema`` and either ``obstacles`` (a list of
``{"x", "y", "radius"}``) or ``obstacle_generator``. Every field is optional; omitted fields
take the paper's defaults. The format is ``uavsim/schemas/scenario.schema.json``.

Loading checks everything and fails with one ``ScenarioError`` whose message is
``"<source>: <json.path>: <problem>"``, e.g. ``simple.json: obstacles[3].radius: must be > 0,
got -1``. The schema covers keys, types and ranges; code covers what a schema cannot: NaN and
infinity, obstacles outside the arena, fixed spawns inside / near obstacles, impossible spawn
separation, and maps where no valid spawn exists (a free-space grid search).
"""
from __future__ import annotations

import dataclasses
import difflib
import json
import math
import os
from functools import lru_cache
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from uavsim import params as P

SCENARIO_DIR = Path(__file__).resolve().parent.parent / "scenarios"
"""Where bundled scenarios live: ``load_scenario("simple")`` reads ``SCENARIO_DIR / "simple.json"``."""
SCHEMA_PATH = Path(__file__).resolve().parent / "schemas" / "scenario.schema.json"

SECTIONS: dict[str, type] = {
    "arena": P.ArenaParams,
    "pursuer": P.PursuerParams,
    "evader": P.EvaderParams,
    "lidar": P.LidarParams,
    "reward": P.RewardParams,
    "episode": P.EpisodeParams,
}
EXTRA_OVERRIDES = ("obstacles", "generator", "pursuer_spawn", "evader_spawn")
"""Keywords accepted by ``load_scenario`` besides the flat names of ``params.OVERRIDES``."""

FEASIBILITY_GRID = 300
"""Grid points per axis (at most) of the free-space search that decides whether a valid spawn exists."""
PER_EPISODE_TEST_DRAWS = 3
"""Per-episode generators are checked on the layouts of ``np.random.default_rng(k)``, k < this."""
MAX_CANDIDATES_PER_OBSTACLE = 200
"""Bound on rejection sampling of non-overlapping obstacles: candidates per requested circle."""

JsonPath = tuple  # a JSON path: a tuple of keys (str) and list indices (int)


class ScenarioError(ValueError):
    """A scenario that cannot be used: ``"<source>: <json.path>: <problem>"``.

    ``source`` is the file (or ``make(..., key=value)`` for an override), ``path`` the JSON path
    of the offending value (``""`` for the whole document), ``problem`` what is wrong with it.
    """

    def __init__(self, source: str, path: str, problem: str) -> None:
        self.source, self.path, self.problem = source, path, problem
        super().__init__(": ".join(part for part in (source, path, problem) if part))


# --------------------------------------------------------------------------------------------
# public API


def bundled_scenarios() -> tuple[str, ...]:
    """Names accepted by ``load_scenario`` as bundled scenarios (``scenarios/*.json``)."""
    return tuple(sorted(p.stem for p in SCENARIO_DIR.glob("*.json")))


def load_scenario(source: Any = "simple", **overrides: Any) -> P.Scenario:
    """Load, validate and build a scenario.

    ``source`` is a bundled name (``"simple"``, ``"complex"``, ``"generated-1000"``), a path to
    a JSON file, a dict in the JSON layout, or a ``Scenario`` (re-validated, then overridden).
    ``overrides`` are the flat names of ``uavsim.params.OVERRIDES`` (``capture_radius=3``,
    ``noise=True``...) plus ``obstacles`` (list of ``(x, y, r)``, dicts or an (N, 3) array),
    ``generator`` (dict as the JSON ``obstacle_generator``, or None), ``pursuer_spawn`` and
    ``evader_spawn`` (dicts as in the JSON, or None to randomise). ``obstacles`` replaces a
    generator and ``generator`` replaces fixed obstacles.

    Raises ``ScenarioError`` (a ``ValueError``) naming the source, the JSON path (or the
    keyword) and the problem.
    """
    data, label, origin = _read_source(source)
    _check_document(data, label)
    if overrides:
        data = _apply_overrides(data, overrides)
        label = f"{label} with {_call_label(overrides)}"
    return _build(data, label, origin)


def draw_obstacles(
    generator: P.ObstacleGenerator, arena: P.ArenaParams, rng: np.random.Generator
) -> np.ndarray:
    """Draw a generator's circles: an (N, 3) float array of x, y, radius.

    Radius ~ U[radius_min, radius_max], centre uniform so that the circle lies inside the
    arena. RNG use (allow_overlap true): one ``rng.uniform`` call each for the N radii, the N
    x's and the N y's, in that order. With allow_overlap false, candidates are drawn the same
    way in batches and accepted in order when they overlap no accepted circle (bounded:
    ``MAX_CANDIDATES_PER_OBSTACLE`` per circle, then ``ScenarioError``).
    """
    if generator.count == 0:
        return np.zeros((0, 3))
    if generator.allow_overlap:
        return _draw_circles(generator, arena, rng, generator.count)
    return _draw_non_overlapping(generator, arena, rng)


def episode_obstacles(scenario: P.Scenario, rng: np.random.Generator) -> np.ndarray:
    """The obstacles of one episode, (N, 3): the fixed layout, or a fresh draw for a
    per-episode generator (consuming ``rng`` as ``draw_obstacles`` documents)."""
    gen = scenario.generator
    if gen is not None and gen.per_episode:
        return draw_obstacles(gen, scenario.arena, rng)
    return obstacles_array(scenario)


def obstacles_array(scenario: P.Scenario) -> np.ndarray:
    """``scenario.obstacles`` as an (N, 3) float array of x, y, radius (N may be 0)."""
    return np.array([(o.x, o.y, o.radius) for o in scenario.obstacles], dtype=float).reshape(-1, 3)


def scenario_to_dict(scenario: P.Scenario) -> dict[str, Any]:
    """A JSON-able dict in the scenario file layout; ``load_scenario`` of it gives the scenario
    back (with ``source`` None). A generator is stored as ``obstacle_generator`` (its fixed
    layout is redrawn identically from the seed), otherwise the obstacles are listed."""
    out: dict[str, Any] = {"name": scenario.name, "description": scenario.description}
    out["arena"] = dataclasses.asdict(scenario.arena)
    if scenario.generator is not None:
        out["obstacle_generator"] = dataclasses.asdict(scenario.generator)
    else:
        out["obstacles"] = [dataclasses.asdict(o) for o in scenario.obstacles]
    for name in ("pursuer", "evader", "lidar", "reward", "episode"):
        out[name] = dataclasses.asdict(getattr(scenario, name))
    return out


# --------------------------------------------------------------------------------------------
# reading and normalising input


def _read_source(source: Any) -> tuple[dict, str, str | None]:
    """-> (document dict, label for error messages, value for ``Scenario.source``)."""
    if isinstance(source, P.Scenario):
        label = source.source or source.name
        return _normalise(scenario_to_dict(source), label, ()), label, source.source
    if isinstance(source, Mapping):
        return _normalise(dict(source), "<dict>", ()), "<dict>", None
    if isinstance(source, (str, os.PathLike)):
        path, label = _resolve_path(source)
        return _normalise(_parse_file(path, label), label, ()), label, str(path)
    raise ScenarioError(
        repr(source), "", "a scenario must be a bundled name, a path to a .json file, a dict or a Scenario"
    )


def _resolve_path(source: str | os.PathLike) -> tuple[Path, str]:
    text = os.fspath(source)
    is_name = isinstance(source, str) and not text.endswith(".json") and "/" not in text and os.sep not in text
    if is_name:
        path = SCENARIO_DIR / f"{text}.json"
        if not path.is_file():
            names = ", ".join(bundled_scenarios()) or "(none found)"
            raise ScenarioError(
                text, "", f"no bundled scenario of that name; bundled: {names} (or pass a path to a .json file)"
            )
        return path, path.name
    path = Path(text)
    if not path.is_file():
        raise ScenarioError(text, "", "no such file" if not path.exists() else "not a file")
    return path, text


def _parse_file(path: Path, label: str) -> Any:
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise ScenarioError(label, "", f"not UTF-8 text (byte {exc.start})") from None
    except OSError as exc:
        raise ScenarioError(label, "", f"cannot read: {exc.strerror or exc}") from None
    try:
        return json.loads(text, object_pairs_hook=_JsonObject.from_pairs)
    except json.JSONDecodeError as exc:
        raise ScenarioError(label, f"line {exc.lineno}, column {exc.colno}", f"invalid JSON: {exc.msg}") from None


class _JsonObject(dict):
    """A parsed JSON object that remembers keys given twice (json keeps the last silently)."""

    duplicates: tuple[str, ...] = ()

    @classmethod
    def from_pairs(cls, pairs: list[tuple[str, Any]]) -> "_JsonObject":
        obj = cls(pairs)
        if len(obj) < len(pairs):
            seen: set[str] = set()
            obj.duplicates = tuple(k for k, _ in pairs if k in seen or seen.add(k))
        return obj


def _normalise(value: Any, label: str, path: JsonPath) -> Any:
    """Plain JSON types (tuples -> lists, numpy -> Python), rejecting NaN/inf with their path."""
    if isinstance(value, np.ndarray):
        value = value.tolist()
    elif isinstance(value, np.generic):
        value = value.item()
    elif dataclasses.is_dataclass(value) and not isinstance(value, type):
        value = dataclasses.asdict(value)
    if isinstance(value, float) and not math.isfinite(value):
        shown = "NaN" if math.isnan(value) else ("Infinity" if value > 0 else "-Infinity")
        raise ScenarioError(label, _fmt_path(path), f"must be a finite number, got {shown}")
    if isinstance(value, _JsonObject) and value.duplicates:
        key = value.duplicates[0]
        raise ScenarioError(label, _fmt_path(path + (key,)), "key given twice in the same object; keep one")
    if isinstance(value, Mapping):
        out = {}
        for key, item in value.items():
            if not isinstance(key, str):
                raise ScenarioError(label, _fmt_path(path), f"keys must be strings, got {key!r}")
            out[key] = _normalise(item, label, path + (key,))
        return out
    if isinstance(value, (list, tuple)):
        return [_normalise(item, label, path + (i,)) for i, item in enumerate(value)]
    return value


# --------------------------------------------------------------------------------------------
# schema validation and error messages


@lru_cache(maxsize=1)
def _validator():
    from jsonschema import Draft202012Validator

    schema = json.loads(SCHEMA_PATH.read_text(encoding="utf-8"))
    return Draft202012Validator(schema)


def scenario_schema() -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) of the scenario format."""
    return _validator().schema


def _check_document(data: Any, label: str) -> None:
    """Schema-validate a whole document (already normalised, so finite)."""
    if not isinstance(data, dict):
        raise ScenarioError(label, "", f"a scenario must be a JSON object {{...}}, got {_kind(data)}")
    if "obstacles" in data and "obstacle_generator" in data:
        raise ScenarioError(label, "obstacle_generator", "give either obstacles or obstacle_generator, not both")
    _raise_schema_error(data, label, lambda path: path)


def _raise_schema_error(data: Any, label: str, map_path) -> None:
    from jsonschema.exceptions import best_match

    error = best_match(_validator().iter_errors(data))
    if error is not None:
        path, problem = _describe(error)
        raise ScenarioError(label, _fmt_path(map_path(path)), problem)


_TYPE_WORDS = {
    "number": "a number",
    "integer": "an integer",
    "boolean": "true or false",
    "object": "an object {...}",
    "array": "a list [...]",
    "string": "a string",
    "null": "null",
}


def _describe(error) -> tuple[JsonPath, str]:
    """A jsonschema error -> (JSON path, problem text a person can act on)."""
    path = tuple(error.absolute_path)
    value, kind, limit = error.instance, error.validator, error.validator_value
    if kind == "type":
        wanted = [limit] if isinstance(limit, str) else list(limit)
        words = " or ".join(_TYPE_WORDS.get(t, t) for t in wanted)
        return path, f"must be {words}, got {_show(value)} ({_kind(value)})"
    bounds = {"exclusiveMinimum": ">", "minimum": ">=", "maximum": "<=", "exclusiveMaximum": "<"}
    if kind in bounds:
        return path, f"must be {bounds[kind]} {_show(limit)}, got {_show(value)}"
    if kind == "additionalProperties":
        known = list(error.schema.get("properties", {}))
        extra = next(k for k in value if k not in known)
        return path + (extra,), _unknown_key_problem(extra, known, "key")
    if kind == "required":
        missing = next(k for k in limit if k not in value)
        return path, f'missing required key "{missing}"'
    if kind == "not" and "description" in limit:
        return path, limit["description"][0].lower() + limit["description"][1:].rstrip(".")
    return path, error.message


def _unknown_key_problem(key: str, known: list[str], what: str) -> str:
    lowered = {k.lower(): k for k in known}
    close = difflib.get_close_matches(key.lower(), list(lowered), n=1, cutoff=0.6)
    if not close:  # an abbreviation such as "r" for "radius"
        close = [k for k in lowered if k.startswith(key.lower())][:2]
        close = close if len(close) == 1 else []
    hint = f'; did you mean "{lowered[close[0]]}"?' if close else "."
    return f"unknown {what}{hint} Valid {what}s: {', '.join(known)}"


def _fmt_path(path: JsonPath) -> str:
    out = ""
    for part in path:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out


def _show(value: Any) -> str:
    if isinstance(value, float) and value.is_integer() and abs(value) < 1e15:
        text = str(int(value))  # 300.0 reads as 300 in a message
    else:
        try:
            text = json.dumps(value)
        except (TypeError, ValueError):
            text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _kind(value: Any) -> str:
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, (int, float)):
        return "a number"
    return {str: "a string", list: "a list", dict: "an object", type(None): "null"}.get(type(value), type(value).__name__)


# --------------------------------------------------------------------------------------------
# overrides


def _call_label(overrides: Mapping[str, Any], only: str | None = None) -> str:
    items = [(k, v) for k, v in overrides.items() if only is None or k == only]
    shown = ", ".join(f"{k}={_short_repr(v)}" for k, v in items)
    return f"make(..., {shown})"


def _short_repr(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def _apply_overrides(data: dict, overrides: Mapping[str, Any]) -> dict:
    """Validate each override on its own (errors name the keyword), then merge into ``data``."""
    data = json.loads(json.dumps(data))  # deep copy of plain JSON
    if overrides.get("obstacles") is not None and overrides.get("generator") is not None:
        raise ScenarioError(_call_label(overrides), "generator", "give either obstacles or generator, not both")
    for key, value in overrides.items():
        label = _call_label(overrides, only=key)
        value = _normalise(value, label, (key,))
        if key in P.OVERRIDES:
            section, field = P.OVERRIDES[key]
            _validate_piece({section: {field: value}}, label, (section, field), (key,))
            data.setdefault(section, {})[field] = value
        elif key == "obstacles":
            value = _obstacle_dicts(value, label)
            _validate_piece({"obstacles": value}, label, ("obstacles",), ("obstacles",))
            data.pop("obstacle_generator", None)
            data["obstacles"] = value
        elif key == "generator":
            data.pop("obstacle_generator", None)
            if value is not None:
                _validate_piece({"obstacle_generator": value}, label, ("obstacle_generator",), ("generator",))
                data.pop("obstacles", None)
                data["obstacle_generator"] = value
        elif key in ("pursuer_spawn", "evader_spawn"):
            section = key.split("_")[0]
            _validate_piece({section: {"spawn": value}}, label, (section, "spawn"), (key,))
            data.setdefault(section, {})["spawn"] = value
        else:
            valid = list(P.OVERRIDES) + list(EXTRA_OVERRIDES)
            raise ScenarioError(label, key, _unknown_key_problem(key, valid, "keyword"))
    return data


def _validate_piece(doc: dict, label: str, prefix: JsonPath, replacement: JsonPath) -> None:
    def map_path(path: JsonPath) -> JsonPath:
        return replacement + path[len(prefix):] if path[: len(prefix)] == prefix else path

    _raise_schema_error(doc, label, map_path)


def _obstacle_dicts(value: Any, label: str) -> Any:
    """Obstacles given as (x, y, r) sequences -> dicts; anything else is left to the schema."""
    if not isinstance(value, list):
        return value
    out = []
    for i, item in enumerate(value):
        if isinstance(item, list):
            if len(item) != 3:
                raise ScenarioError(
                    label, f"obstacles[{i}]", f'must be (x, y, radius) or {{"x", "y", "radius"}}, got {_show(item)}'
                )
            item = dict(zip(("x", "y", "radius"), item))
        out.append(item)
    return out


# --------------------------------------------------------------------------------------------
# building the dataclasses and the checks a schema cannot make


def _build(data: dict, label: str, origin: str | None) -> P.Scenario:
    arena = _section(P.ArenaParams, data.get("arena", {}))
    generator = None
    if "obstacle_generator" in data:
        generator = _section(P.ObstacleGenerator, data["obstacle_generator"])
    obstacles = tuple(_section(P.Obstacle, o) for o in data.get("obstacles", []))
    scenario = P.Scenario(
        name=data.get("name", P.Scenario.name),
        description=data.get("description", P.Scenario.description),
        arena=arena,
        obstacles=obstacles,
        generator=generator,
        pursuer=_section(P.PursuerParams, data.get("pursuer", {})),
        evader=_section(P.EvaderParams, data.get("evader", {})),
        lidar=_section(P.LidarParams, data.get("lidar", {})),
        reward=_section(P.RewardParams, data.get("reward", {})),
        episode=_section(P.EpisodeParams, data.get("episode", {})),
        source=origin,
    )
    _check_ranges(scenario, label)
    _check_obstacles_inside(obstacles_array(scenario), arena, label)
    if generator is not None and not generator.per_episode:
        layout = _draw_for_check(generator, arena, generator.seed, label)
        scenario = dataclasses.replace(scenario, obstacles=tuple(P.Obstacle(*map(float, row)) for row in layout))
    _check_spawns(scenario, label)
    return scenario


_CASTS = {"float": float, "int": int, "bool": bool, "str": str}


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


def _check_ranges(s: P.Scenario, label: str) -> None:
    """Cross-field ranges: v0 <= v_max, the generator's radii, room for spawns."""
    w, h = s.arena.width, s.arena.height
    if s.pursuer.v0 > s.pursuer.v_max:
        raise ScenarioError(label, "pursuer.v0", f"must be <= pursuer.v_max ({_show(s.pursuer.v_max)}), got {_show(s.pursuer.v0)}")
    gen = s.generator
    if gen is not None:
        if gen.radius_min > gen.radius_max:
            raise ScenarioError(
                label, "obstacle_generator.radius_min",
                f"must be <= radius_max ({_show(gen.radius_max)}), got {_show(gen.radius_min)}",
            )
        if 2 * gen.radius_max > min(w, h):
            raise ScenarioError(
                label, "obstacle_generator.radius_max",
                f"a circle of radius {_show(gen.radius_max)} cannot fit in the {_show(w)} x {_show(h)} arena "
                f"(must be <= {_show(min(w, h) / 2)})",
            )
    c = s.episode.spawn_clearance
    if 2 * c >= min(w, h):
        raise ScenarioError(
            label, "episode.spawn_clearance",
            f"{_show(c)} leaves no room for a spawn in the {_show(w)} x {_show(h)} arena "
            f"(spawns must be at least this far from every wall; must be < {_show(min(w, h) / 2)})",
        )
    random_spawns = s.pursuer.spawn is None or s.evader.spawn is None
    diagonal = math.hypot(w - 2 * c, h - 2 * c)
    if random_spawns and s.episode.min_spawn_separation > diagonal:
        raise ScenarioError(
            label, "episode.min_spawn_separation",
            f"{_show(s.episode.min_spawn_separation)} is more than any two spawns can be apart "
            f"(the diagonal of the spawn area, {diagonal:.4g}, in a {_show(w)} x {_show(h)} arena with "
            f"spawn_clearance {_show(c)})",
        )


def _check_obstacles_inside(obs: np.ndarray, arena: P.ArenaParams, label: str) -> None:
    if len(obs) == 0:
        return
    x, y, r = obs.T
    w, h = arena.width, arena.height
    tests = (
        (x - r < 0, "left wall (x - radius = {v} < 0)", x - r),
        (x + r > w, f"right wall (x + radius = {{v}} > width {_show(w)})", x + r),
        (y - r < 0, "bottom wall (y - radius = {v} < 0)", y - r),
        (y + r > h, f"top wall (y + radius = {{v}} > height {_show(h)})", y + r),
    )
    bad = np.flatnonzero(np.any([t[0] for t in tests], axis=0))
    if len(bad) == 0:
        return
    i = int(bad[0])
    for mask, text, values in tests:
        if mask[i]:
            raise ScenarioError(
                label, f"obstacles[{i}]",
                f"circle (x={_num(x[i])}, y={_num(y[i])}, radius={_num(r[i])}) extends past the "
                + text.format(v=_num(values[i]))
                + f"; obstacles must lie fully inside the {_show(w)} x {_show(h)} arena",
            )


def _num(value: float) -> str:
    return f"{float(value):.6g}"


def _draw_for_check(gen: P.ObstacleGenerator, arena: P.ArenaParams, seed: int, label: str) -> np.ndarray:
    try:
        return draw_obstacles(gen, arena, np.random.default_rng(seed))
    except ScenarioError as exc:
        raise ScenarioError(label, "obstacle_generator", exc.problem) from None


def _layouts_to_check(s: P.Scenario, label: str):
    """Yield (layout (N, 3), words naming it, JSON path of the obstacles)."""
    gen = s.generator
    if gen is not None and gen.per_episode:
        for k in range(PER_EPISODE_TEST_DRAWS):
            layout = _draw_for_check(gen, s.arena, k, label)
            yield layout, f"the per-episode test draw np.random.default_rng({k})", "obstacle_generator"
    else:
        path = "obstacle_generator" if gen is not None else "obstacles"
        yield obstacles_array(s), "", path


def _check_spawns(s: P.Scenario, label: str) -> None:
    """Fixed spawns valid, and a valid random spawn exists, on every layout to check."""
    fixed = {"pursuer": s.pursuer.spawn, "evader": s.evader.spawn}
    for layout, draw_words, obstacles_path in _layouts_to_check(s, label):
        for who, spawn in fixed.items():
            if spawn is not None:
                _check_fixed_spawn(who, (spawn.x, spawn.y), layout, draw_words, s, label)
        if fixed["pursuer"] is not None and fixed["evader"] is not None:
            _check_fixed_pair(s, label)
        else:
            _check_feasible(s, layout, draw_words, obstacles_path, label)


def _check_fixed_spawn(who, xy, layout, draw_words, s: P.Scenario, label: str) -> None:
    path, c = f"{who}.spawn", s.episode.spawn_clearance
    w, h = s.arena.width, s.arena.height
    x, y = xy
    at = f"({_num(x)}, {_num(y)})"
    if not (0 <= x <= w and 0 <= y <= h):
        raise ScenarioError(label, path, f"{at} is outside the {_show(w)} x {_show(h)} arena")
    walls = {"left": x, "right": w - x, "bottom": y, "top": h - y}
    wall, gap = min(walls.items(), key=lambda kv: kv[1])
    if gap < c:
        raise ScenarioError(
            label, path,
            f"{at} is {_num(gap)} from the {wall} wall; spawns must be at least episode.spawn_clearance = {_show(c)} from every wall",
        )
    if len(layout) == 0:
        return
    surface = np.hypot(layout[:, 0] - x, layout[:, 1] - y) - layout[:, 2]
    i = int(np.argmin(surface))
    if surface[i] >= c:
        return
    ox, oy, r = layout[i]
    where = f"obstacles[{i}]" if not draw_words else f"an obstacle of {draw_words}"
    circle = f"{where} (x={_num(ox)}, y={_num(oy)}, radius={_num(r)})"
    if surface[i] < 0:
        raise ScenarioError(label, path, f"{at} is inside {circle}")
    raise ScenarioError(
        label, path,
        f"{at} is {_num(surface[i])} from the surface of {circle}; spawns must be at least "
        f"episode.spawn_clearance = {_show(c)} from every obstacle surface",
    )


def _check_fixed_pair(s: P.Scenario, label: str) -> None:
    p, e, sep = s.pursuer.spawn, s.evader.spawn, s.episode.min_spawn_separation
    d = math.hypot(p.x - e.x, p.y - e.y)
    if d < sep:
        raise ScenarioError(
            label, "evader.spawn",
            f"({_num(e.x)}, {_num(e.y)}) is {_num(d)} from the pursuer's fixed spawn ({_num(p.x)}, {_num(p.y)}); must be at least episode.min_spawn_separation = {_show(sep)}",
        )


def _check_feasible(s: P.Scenario, layout: np.ndarray, draw_words: str, obstacles_path: str, label: str) -> None:
    """Decide on a grid whether a valid random spawn (pair) exists; raise if not."""
    c, sep = s.episode.spawn_clearance, s.episode.min_spawn_separation
    hull = free_space_extremes(layout, s.arena, c)
    fixed = s.pursuer.spawn or s.evader.spawn
    where = f" in {draw_words}" if draw_words else ""
    rule = f"(spawns need episode.spawn_clearance = {_show(c)} from every wall and obstacle surface)"
    if len(hull) == 0:
        raise ScenarioError(label, obstacles_path, f"no valid spawn exists{where}: no free point in the arena {rule}")
    if fixed is not None:
        reach = float(np.max(np.hypot(hull[:, 0] - fixed.x, hull[:, 1] - fixed.y)))
        if reach < sep:
            other = "evader" if s.pursuer.spawn is not None else "pursuer"
            raise ScenarioError(
                label, obstacles_path,
                f"no valid {other} spawn exists{where}: no free point is at least episode.min_spawn_separation = "
                f"{_show(sep)} from the fixed spawn at ({_num(fixed.x)}, {_num(fixed.y)}) (farthest: {_num(reach)}) {rule}",
            )
        return
    diff = hull[:, None, :] - hull[None, :, :]
    widest = float(np.sqrt(np.max(np.einsum("ijk,ijk->ij", diff, diff))))
    if widest < sep:
        raise ScenarioError(
            label, obstacles_path,
            f"no valid spawn pair exists{where}: no two free points are at least episode.min_spawn_separation = "
            f"{_show(sep)} apart (widest: {_num(widest)}) {rule}",
        )


def free_space_grid(obstacles: np.ndarray, arena: P.ArenaParams, clearance: float):
    """A grid over the spawn area [c, w-c] x [c, h-c]: -> (xs, ys, free[ny, nx] bool).

    A grid point is free when it is at least ``clearance`` from every obstacle surface, i.e.
    a valid spawn. Each obstacle clears only the cells of its bounding box (vectorised per
    obstacle), so 1000 obstacles cost milliseconds.
    """
    c = clearance
    span = max(arena.width - 2 * c, arena.height - 2 * c)
    step = span / (FEASIBILITY_GRID - 1)
    xs = np.linspace(c, arena.width - c, max(2, int(math.ceil((arena.width - 2 * c) / step)) + 1))
    ys = np.linspace(c, arena.height - c, max(2, int(math.ceil((arena.height - 2 * c) / step)) + 1))
    free = np.ones((len(ys), len(xs)), dtype=bool)
    for x, y, r in np.asarray(obstacles, dtype=float).reshape(-1, 3):
        reach = r + c
        i0, i1 = np.searchsorted(xs, [x - reach, x + reach])
        j0, j1 = np.searchsorted(ys, [y - reach, y + reach])
        if i0 >= i1 or j0 >= j1:
            continue
        d2 = (xs[None, i0:i1] - x) ** 2 + (ys[j0:j1, None] - y) ** 2
        free[j0:j1, i0:i1] &= d2 >= reach * reach
    return xs, ys, free


def free_space_extremes(obstacles: np.ndarray, arena: P.ArenaParams, clearance: float) -> np.ndarray:
    """The leftmost and rightmost free grid point of every grid row, (M, 2).

    Every vertex of the free points' convex hull is among them, so the farthest free point from
    any point, and the widest pair of free points, are found among these M <= 2 * rows points.
    """
    xs, ys, free = free_space_grid(obstacles, arena, clearance)
    rows = np.flatnonzero(free.any(axis=1))
    if len(rows) == 0:
        return np.zeros((0, 2))
    first = np.argmax(free[rows], axis=1)
    last = free.shape[1] - 1 - np.argmax(free[rows, ::-1], axis=1)
    pts_x = np.concatenate([xs[first], xs[last]])
    pts_y = np.concatenate([ys[rows], ys[rows]])
    return np.column_stack([pts_x, pts_y])


# --------------------------------------------------------------------------------------------
# obstacle generation


def _draw_circles(gen: P.ObstacleGenerator, arena: P.ArenaParams, rng: np.random.Generator, n: int) -> np.ndarray:
    r = rng.uniform(gen.radius_min, gen.radius_max, n)
    x = rng.uniform(r, arena.width - r)
    y = rng.uniform(r, arena.height - r)
    return np.column_stack([x, y, r])


def _draw_non_overlapping(gen: P.ObstacleGenerator, arena: P.ArenaParams, rng: np.random.Generator) -> np.ndarray:
    """Sequential rejection sampling, candidates drawn in vectorised batches."""
    n = gen.count
    placed = np.empty((n, 3))
    k, tried, budget = 0, 0, MAX_CANDIDATES_PER_OBSTACLE * n
    while k < n and tried < budget:
        batch = _draw_circles(gen, arena, rng, max(64, 2 * (n - k)))
        tried += len(batch)
        # reject candidates overlapping circles placed before this batch, all at once
        dx = batch[:, None, 0] - placed[None, :k, 0]
        dy = batch[:, None, 1] - placed[None, :k, 1]
        clear = np.all(dx * dx + dy * dy >= (batch[:, None, 2] + placed[None, :k, 2]) ** 2, axis=1)
        k0 = k
        for cand in batch[clear]:
            new = placed[k0:k]
            if np.all(np.hypot(new[:, 0] - cand[0], new[:, 1] - cand[1]) >= new[:, 2] + cand[2]):
                placed[k] = cand
                k += 1
                if k == n:
                    break
    if k < n:
        raise ScenarioError(
            "draw_obstacles", "obstacle_generator",
            f"could not place {n} non-overlapping circles of radius {_show(gen.radius_min)}-{_show(gen.radius_max)} "
            f"in the {_show(arena.width)} x {_show(arena.height)} arena (placed {k} in {tried} tries); "
            "lower count or radius_max, or set allow_overlap to true",
        )
    return placed
