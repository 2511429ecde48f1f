"""Scripted input for ``uavsim edit --events FILE.jsonl``: one JSON object per line.

Coordinates are world units (as in the map file), so a script does not depend on the window's
size. Each event becomes the pygame events a person would make (posted into the window's queue,
so the same code handles them), one per frame:

    {"type": "click", "x": 100, "y": 150}                  left click (button 3: right click)
    {"type": "drag", "from": [100, 150], "to": [120, 150]} press, move in "steps" (5), release
    {"type": "down" | "up" | "move", "x": 10, "y": 20}     one mouse event ("button" for down/up)
    {"type": "scroll", "x": 100, "y": 150, "dy": 2}        the wheel over a point (dy > 0: larger)
    {"type": "key", "key": "z", "mods": ["ctrl"]}          a key, as pygame names it ("delete", "[")
    {"type": "wait", "frames": 30}                         let frames pass (a flight flies on)
    {"type": "quit"}                                       close the window

Blank lines and lines starting with ``#`` are skipped.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

TYPES = ("click", "drag", "down", "up", "move", "scroll", "key", "wait", "quit")
MODS = ("ctrl", "shift")


class ScriptError(ValueError):
    """A bad events file: ``"FILE:LINE: problem"``."""


def _shown(value: object) -> str:
    """``value`` as JSON for a message, shortened: a hostile line may hold megabytes."""
    text = json.dumps(value)
    return text if len(text) <= 80 else text[:77] + "..."


def _number(item: dict, key: str, where: str) -> float:
    value = item.get(key)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ScriptError(f"{where}: {key!r} must be a finite number, got {_shown(value)}")
    return float(value)


def _point(item: dict, key: str, where: str) -> list[float]:
    value = item.get(key)
    if not (isinstance(value, list) and len(value) == 2):
        raise ScriptError(f"{where}: {key!r} must be [x, y], got {_shown(value)}")
    return [_number({"v": v}, "v", f"{where}: {key}") for v in value]


def check_item(item: object, where: str) -> dict:
    """One event, checked and completed with its defaults."""
    if not isinstance(item, dict):
        raise ScriptError(f"{where}: an event must be a JSON object, got {_shown(item)}")
    kind = item.get("type")
    if kind not in TYPES:
        raise ScriptError(f"{where}: unknown type {_shown(kind)}; types: {', '.join(TYPES)}")
    out = {"type": kind}
    if kind in ("click", "down", "up", "move", "scroll"):
        out["x"], out["y"] = _number(item, "x", where), _number(item, "y", where)
    if kind in ("click", "down", "up", "drag"):
        button = item.get("button", 1)
        if button not in (1, 3):
            raise ScriptError(f"{where}: 'button' must be 1 (left) or 3 (right), got {_shown(button)}")
        out["button"] = button
    if kind == "drag":
        out["from"], out["to"] = _point(item, "from", where), _point(item, "to", where)
        steps = item.get("steps", 5)
        if not (isinstance(steps, int) and not isinstance(steps, bool) and 1 <= steps <= 1000):
            raise ScriptError(f"{where}: 'steps' must be an integer from 1 to 1000, got {_shown(steps)}")
        out["steps"] = steps
    if kind == "scroll":
        out["dy"] = int(_number(item, "dy", where))
    if kind == "key":
        key, mods = item.get("key"), item.get("mods", [])
        if not isinstance(key, str) or not key:
            raise ScriptError(f"{where}: 'key' must be a key name such as \"z\" or \"delete\", got {_shown(key)}")
        if not (isinstance(mods, list) and all(m in MODS for m in mods)):
            raise ScriptError(f"{where}: 'mods' must be a list of {', '.join(MODS)}, got {_shown(mods)}")
        out["key"], out["mods"] = key.lower(), list(mods)
    if kind == "wait":
        frames = item.get("frames")
        if not (isinstance(frames, int) and not isinstance(frames, bool) and 0 <= frames <= 1_000_000):
            raise ScriptError(f"{where}: 'frames' must be an integer >= 0, got {_shown(frames)}")
        out["frames"] = frames
    return out


def parse(text: str, label: str) -> list[dict]:
    """The events of a JSONL text (``label`` names it in errors)."""
    events = []
    for n, line in enumerate(text.splitlines(), start=1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        where = f"{label}:{n}"
        try:
            item = json.loads(line)
        except json.JSONDecodeError as exc:
            raise ScriptError(f"{where}: invalid JSON: {exc.msg}") from None
        except RecursionError:  # the parser recurses; an event is one flat object
            raise ScriptError(f"{where}: JSON nested too deep to read; an event is one flat object") from None
        events.append(check_item(item, where))
    return events


MAX_BYTES = 16 << 20
"""An events file larger than this (16 MiB) is refused unread."""


def read(path: Path) -> list[dict]:
    from agents.fileio import UserFileError, read_user_text

    try:  # a regular file only (a FIFO would block), at most MAX_BYTES read
        text = read_user_text(path, max_bytes=MAX_BYTES)
    except UserFileError as exc:
        raise ScriptError(str(exc)) from None
    return parse(text, str(path))


def check_keys(events: list[dict], key_code) -> None:
    """Every key named in ``events`` is one pygame knows (``key_code`` raises for others)."""
    for item in events:
        if item["type"] == "key":
            try:
                key_code(item["key"])
            except ValueError:
                raise ScriptError(f"unknown key {item['key']!r} (pygame key names: a, delete, left, [, ...)") from None
