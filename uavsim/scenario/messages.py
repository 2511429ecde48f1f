"""Schema validation, and jsonschema's errors reworded as ``ScenarioError`` messages a person can act on."""
from __future__ import annotations

import json
from functools import lru_cache
from pathlib import Path
from typing import Any, Callable

from .errors import JsonPath, ScenarioError, fmt_path, kind, show, unknown_key_problem

SCHEMA_PATH = Path(__file__).resolve().parent.parent / "schemas" / "scenario.schema.json"

_TYPE_WORDS = {
    "number": "a number",
    "integer": "an integer",
    "boolean": "true or false",
    "object": "an object {...}",
    "array": "a list [...]",
    "string": "a string",
    "null": "null",
}


@lru_cache(maxsize=1)
def _validator():
    from jsonschema import Draft202012Validator

    schema = json.loads(SCHEMA_PATH.read_text(encoding="utf-8"))
    return Draft202012Validator(schema)


def scenario_schema() -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) of the scenario format."""
    return _validator().schema


def check_document(data: Any, label: str) -> None:
    """Schema-validate a whole document (already normalised, so finite)."""
    if not isinstance(data, dict):
        raise ScenarioError(label, "", f"a scenario must be a JSON object {{...}}, got {kind(data)}")
    given = [k for k in ("obstacles", "obstacle_generator", "obstacle_layouts") if k in data]
    if len(given) > 1:
        raise ScenarioError(label, given[1], f"give either {given[0]} or {given[1]}, not both")
    raise_schema_error(data, label, lambda path: path)


def raise_schema_error(data: Any, label: str, map_path: Callable[[JsonPath], JsonPath]) -> None:
    """Raise the best-matching schema error of ``data``, its path passed through ``map_path``."""
    from jsonschema.exceptions import best_match

    error = best_match(_validator().iter_errors(data))
    if error is not None:
        path, problem = describe(error)
        raise ScenarioError(label, fmt_path(map_path(path)), problem)


def describe(error) -> tuple[JsonPath, str]:
    """A jsonschema error -> (JSON path, problem text a person can act on)."""
    path = tuple(error.absolute_path)
    value, validator, limit = error.instance, error.validator, error.validator_value
    if validator == "type":
        wanted = [limit] if isinstance(limit, str) else list(limit)
        words = " or ".join(_TYPE_WORDS.get(t, t) for t in wanted)
        return path, f"must be {words}, got {show(value)} ({kind(value)})"
    bounds = {"exclusiveMinimum": ">", "minimum": ">=", "maximum": "<=", "exclusiveMaximum": "<"}
    if validator in bounds:
        return path, f"must be {bounds[validator]} {show(limit)}, got {show(value)}"
    if validator == "additionalProperties":
        known = list(error.schema.get("properties", {}))
        extra = next(k for k in value if k not in known)
        return path + (extra,), unknown_key_problem(extra, known, "key")
    if validator == "maxItems":  # jsonschema's own message would print the whole list
        return path, f"must have at most {limit} items, got {len(value)}"
    if validator == "required":
        missing = next(k for k in limit if k not in value)
        return path, f'missing required key "{missing}"'
    if validator == "not" and "description" in limit:
        return path, limit["description"][0].lower() + limit["description"][1:].rstrip(".")
    return path, error.message
