"""Reading a scenario source (bundled name, path, dict or ``Scenario``) into a plain JSON document."""
from __future__ import annotations

import dataclasses
import errno
import json
import math
import os
import stat
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from uavsim import params as P

from .build import scenario_to_dict
from .errors import JsonPath, ScenarioError, fmt_path

_PACKAGED = Path(__file__).resolve().parent.parent / "scenarios"  # uavsim/scenarios/ in an installed wheel
SCENARIO_DIR = _PACKAGED if _PACKAGED.is_dir() else Path(__file__).resolve().parent.parent.parent / "scenarios"
"""Where bundled scenarios live: ``load_scenario("simple")`` reads ``SCENARIO_DIR / "simple.json"``
(``scenarios/`` beside the package in a source checkout, ``uavsim/scenarios/`` in a wheel)."""
MAX_DEPTH = 32
"""Deepest nesting of objects and lists accepted (a valid scenario needs 4: ``evader.spawn.vx``)."""
MAX_BYTES = 64 << 20
"""Largest scenario file read (64 MiB; ``generated-1000`` with its 1000 circles is under 100 kB)."""
MAX_INTEGER = 2 ** 64
"""Integers must be smaller than this in magnitude (the schema's own bounds are far tighter)."""


def bundled_scenarios() -> tuple[str, ...]:
    """Names accepted by ``load_scenario`` as bundled scenarios (``scenarios/*.json``)."""
    return tuple(sorted(p.stem for p in SCENARIO_DIR.glob("*.json")))


def read_source(source: Any) -> tuple[dict, str, str | None]:
    """-> (document dict, label for error messages, value for ``Scenario.source``)."""
    if isinstance(source, P.Scenario):
        label = source.source or source.name
        return normalise(scenario_to_dict(source), label, ()), label, source.source
    if isinstance(source, Mapping):
        return normalise(dict(source), "<dict>", ()), "<dict>", None
    if isinstance(source, (str, os.PathLike)):
        path, label = _resolve_path(source)
        return normalise(_parse_file(path, label), label, ()), label, str(path)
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
        raise ScenarioError(text, "", _not_a_file(path))
    return path, text


def _not_a_file(path: Path) -> str:
    """Why ``path`` cannot be read as a scenario file (without opening it: a FIFO would block)."""
    try:
        mode = path.stat().st_mode
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            return "a symbolic link loop"
        return "no such file" if exc.errno == errno.ENOENT else f"cannot read: {exc.strerror or exc}"
    if stat.S_ISDIR(mode):
        return "not a file (a directory)"
    return "not a file" + (" (a FIFO (named pipe))" if stat.S_ISFIFO(mode) else "")


def _parse_file(path: Path, label: str) -> Any:
    try:
        size = path.stat().st_size
        with path.open("rb") as f:  # never more than MAX_BYTES read: a sparse 5 GB file is refused unread
            raw = f.read(MAX_BYTES + 1) if size <= MAX_BYTES else b""
        if size > MAX_BYTES or len(raw) > MAX_BYTES:
            raise ScenarioError(label, "", f"larger than {MAX_BYTES:,} bytes: not a scenario file")
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ScenarioError(label, "", f"not UTF-8 text (byte {exc.start})") from None
    except OSError as exc:
        raise ScenarioError(label, "", f"cannot read: {exc.strerror or exc}") from None
    try:
        return json.loads(text, object_pairs_hook=_JsonObject.from_pairs, parse_int=_parse_int)
    except json.JSONDecodeError as exc:
        raise ScenarioError(label, f"line {exc.lineno}, column {exc.colno}", f"invalid JSON: {exc.msg}") from None
    except RecursionError:  # json nests by recursion: find where the text gets too deep, without it
        path = _too_deep_at(text)
        raise ScenarioError(label, fmt_path(path or ()), _too_deep_problem()) from None


class _HugeInteger:
    """An integer literal too long to convert (Python refuses over 4300 digits); ``normalise``
    reports it with its JSON path."""

    def __init__(self, digits: int) -> None:
        self.digits = digits


def _parse_int(text: str) -> int | _HugeInteger:
    digits = len(text.lstrip("-"))
    return _HugeInteger(digits) if digits > 40 else int(text)


def _too_deep_problem() -> str:
    return f"nested more than {MAX_DEPTH} levels deep; a scenario needs at most 4 (as in evader.spawn.vx)"


def _too_deep_at(text: str) -> JsonPath | None:
    """The JSON path of the first object or list in ``text`` that opens at nesting depth
    ``MAX_DEPTH`` (the path ``normalise`` would report), found by a scan without recursion."""
    stack: list = []  # per open container: its current key (object) or index (list)
    last_string, i, n = None, 0, len(text)
    while i < n:
        ch = text[i]
        if ch == '"':
            j = i + 1
            while j < n and text[j] != '"':
                j += 2 if text[j] == "\\" else 1
            try:
                last_string = json.loads(text[i : j + 1])
            except ValueError:
                last_string = text[i + 1 : j]
            i = j
        elif ch in "[{":
            if len(stack) == MAX_DEPTH:
                return tuple(stack)
            stack.append(0 if ch == "[" else None)
        elif ch in "]}" and stack:
            stack.pop()
        elif ch == ":" and stack:
            stack[-1] = last_string
        elif ch == "," and stack and isinstance(stack[-1], int):
            stack[-1] += 1
        i += 1
    return None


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


def normalise(value: Any, label: str, path: JsonPath) -> Any:
    """Plain JSON types (tuples -> lists, numpy -> Python), rejecting NaN/inf with their path."""
    if isinstance(value, np.ndarray):
        value = value.tolist()
    elif isinstance(value, np.generic):
        value = value.item()
    elif dataclasses.is_dataclass(value) and not isinstance(value, type):
        value = dataclasses.asdict(value)
    if isinstance(value, (Mapping, list, tuple)) and len(path) >= MAX_DEPTH:
        raise ScenarioError(label, fmt_path(path), _too_deep_problem())
    if isinstance(value, _HugeInteger) or (
        isinstance(value, int) and not isinstance(value, bool) and abs(value) >= MAX_INTEGER
    ):
        digits = value.digits if isinstance(value, _HugeInteger) else _digits(value)
        raise ScenarioError(label, fmt_path(path), f"must be a number of magnitude < 2^64, got an integer of {digits} digits")
    if isinstance(value, float) and not math.isfinite(value):
        shown = "NaN" if math.isnan(value) else ("Infinity" if value > 0 else "-Infinity")
        raise ScenarioError(label, fmt_path(path), f"must be a finite number, got {shown}")
    if isinstance(value, _JsonObject) and value.duplicates:
        key = value.duplicates[0]
        raise ScenarioError(label, fmt_path(path + (key,)), "key given twice in the same object; keep one")
    if isinstance(value, Mapping):
        out = {}
        for key, item in value.items():
            if not isinstance(key, str):
                raise ScenarioError(label, fmt_path(path), f"keys must be strings, got {key!r}")
            out[key] = normalise(item, label, path + (key,))
        return out
    if isinstance(value, (list, tuple)):
        return [normalise(item, label, path + (i,)) for i, item in enumerate(value)]
    return value


def _digits(value: int) -> int:
    """Decimal digits of ``|value|``, without ``str`` (which refuses over 4300 digits)."""
    value = abs(value)
    estimate = max(1, int(value.bit_length() * math.log10(2)))
    return estimate + (value >= 10 ** estimate)
