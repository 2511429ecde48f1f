"""``load_scenario(..., **overrides)``: each keyword validated on its own (errors name it), then merged."""
from __future__ import annotations

import json
from typing import Any, Mapping

from uavsim import params as P

from .errors import JsonPath, ScenarioError, show, unknown_key_problem
from .messages import raise_schema_error
from .reading import normalise

EXTRA_OVERRIDES = ("obstacles", "generator", "guide", "pursuer_spawn", "evader_spawn")
"""Keywords accepted by ``load_scenario`` besides the flat names of ``params.OVERRIDES``."""


def call_label(overrides: Mapping[str, Any], only: str | None = None) -> str:
    """``make(..., key=value, ...)``: the source named in an override's error message."""
    items = [(k, v) for k, v in overrides.items() if only is None or k == only]
    shown = ", ".join(f"{k}={_short_repr(v)}" for k, v in items)
    return f"make(..., {shown})"


def _short_repr(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def apply_overrides(data: dict, overrides: Mapping[str, Any]) -> dict:
    """Validate each override on its own (errors name the keyword), then merge into ``data``."""
    data = json.loads(json.dumps(data))  # deep copy of plain JSON
    if overrides.get("obstacles") is not None and overrides.get("generator") is not None:
        raise ScenarioError(call_label(overrides), "generator", "give either obstacles or generator, not both")
    for key, value in overrides.items():
        label = call_label(overrides, only=key)
        value = normalise(value, label, (key,))
        if key in P.OVERRIDES:
            section, field = P.OVERRIDES[key]
            _validate_piece({section: {field: value}}, label, (section, field), (key,))
            data.setdefault(section, {})[field] = value
        elif key == "obstacles":
            value = _obstacle_dicts(value, label)
            _validate_piece({"obstacles": value}, label, ("obstacles",), ("obstacles",))
            data.pop("obstacle_generator", None)
            data.pop("obstacle_layouts", None)
            data["obstacles"] = value
        elif key == "generator":
            data.pop("obstacle_generator", None)
            if value is not None:
                _validate_piece({"obstacle_generator": value}, label, ("obstacle_generator",), ("generator",))
                data.pop("obstacles", None)
                data.pop("obstacle_layouts", None)
                data["obstacle_generator"] = value
        elif key == "guide":
            data.pop("guide", None)
            if value is not None:
                _validate_piece({"guide": value}, label, ("guide",), ("guide",))
                data["guide"] = value
        elif key in ("pursuer_spawn", "evader_spawn"):
            section = key.split("_")[0]
            _validate_piece({section: {"spawn": value}}, label, (section, "spawn"), (key,))
            data.setdefault(section, {})["spawn"] = value
        else:
            valid = list(P.OVERRIDES) + list(EXTRA_OVERRIDES)
            raise ScenarioError(label, key, unknown_key_problem(key, valid, "keyword"))
    return data


def _validate_piece(doc: dict, label: str, prefix: JsonPath, replacement: JsonPath) -> None:
    def map_path(path: JsonPath) -> JsonPath:
        return replacement + path[len(prefix):] if path[: len(prefix)] == prefix else path

    raise_schema_error(doc, label, map_path)


def _obstacle_dicts(value: Any, label: str) -> Any:
    """Obstacles given as (x, y, r) sequences -> dicts; anything else is left to the schema."""
    if not isinstance(value, list):
        return value
    out = []
    for i, item in enumerate(value):
        if isinstance(item, list):
            if len(item) != 3:
                raise ScenarioError(
                    label, f"obstacles[{i}]", f'must be (x, y, radius) or {{"x", "y", "radius"}}, got {show(item)}'
                )
            item = dict(zip(("x", "y", "radius"), item))
        out.append(item)
    return out
