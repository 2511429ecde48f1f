"""``ScenarioError`` and the wording every scenario message shares (JSON paths, values, kinds)."""
from __future__ import annotations

import difflib
import json
from typing import Any

JsonPath = tuple  # a JSON path: a tuple of keys (str) and list indices (int)


class ScenarioError(ValueError):
    """A scenario that cannot be used: ``"<source>: <json.path>: <problem>"``.

    ``source`` is the file (or ``make(..., key=value)`` for an override), ``path`` the JSON path
    of the offending value (``""`` for the whole document), ``problem`` what is wrong with it.
    """

    def __init__(self, source: str, path: str, problem: str) -> None:
        self.source, self.path, self.problem = source, path, problem
        super().__init__(": ".join(part for part in (source, path, problem) if part))

    def __reduce__(self):
        # Copied and pickled with its three parts: Ray Tune and multiprocessing copy an exception
        # to report it, and the default reduction would call __init__ with the message alone.
        return type(self), (self.source, self.path, self.problem)


def fmt_path(path: JsonPath) -> str:
    """``("obstacles", 3, "radius")`` -> ``"obstacles[3].radius"``."""
    out = ""
    for part in path:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out


def show(value: Any) -> str:
    """A value as a message shows it: JSON, whole floats without ``.0``, at most 60 characters."""
    if isinstance(value, float) and value.is_integer() and abs(value) < 1e15:
        text = str(int(value))  # 300.0 reads as 300 in a message
    else:
        try:
            text = json.dumps(value)
        except (TypeError, ValueError):
            text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def kind(value: Any) -> str:
    """The JSON kind of a value in words: ``"a number"``, ``"a list"``..."""
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, (int, float)):
        return "a number"
    return {str: "a string", list: "a list", dict: "an object", type(None): "null"}.get(type(value), type(value).__name__)


def num(value: float) -> str:
    """A computed coordinate or distance, six significant digits."""
    return f"{float(value):.6g}"


def unknown_key_problem(key: str, known: list[str], what: str) -> str:
    """``unknown key; did you mean "radius"? Valid keys: ...`` (close match or unique prefix)."""
    lowered = {k.lower(): k for k in known}
    close = difflib.get_close_matches(key.lower(), list(lowered), n=1, cutoff=0.6)
    if not close:  # an abbreviation such as "r" for "radius"
        close = [k for k in lowered if k.startswith(key.lower())][:2]
        close = close if len(close) == 1 else []
    hint = f'; did you mean "{lowered[close[0]]}"?' if close else "."
    return f"unknown {what}{hint} Valid {what}s: {', '.join(known)}"
