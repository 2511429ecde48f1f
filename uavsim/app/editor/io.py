"""Map files for the editor: read one (or start a new one), write it back diff-friendly.

The written text is the shipped maps' layout (``scenarios/simple.json``): two-space indents, one
obstacle per line as ``{"x": 80, "y": 220, "radius": 20}``, the keys in the order the file had
them (new keys at their place in ``CANONICAL_ORDER``), the ``$schema`` line first, a final
newline. Everything the editor does not edit (name, description, lidar, reward...) is written
back as it was read, so loading and saving a map without edits gives the same text. Files are
written atomically (``agents.fileio.atomic_write_text``, mode 0644) after a schema check.
"""
from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from uavsim import params as P
from uavsim.scenario import SCHEMA_PATH, ScenarioError
from uavsim.scenario.messages import check_document
from uavsim.scenario.reading import read_source

from . import model as M

CANONICAL_ORDER = ("$schema", "name", "description", "arena", "obstacles", "obstacle_generator",
                   "pursuer", "evader", "lidar", "reward", "episode")
"""Where a key the file lacked is put when the editor adds it (the shipped maps' order)."""
RECOVERY_SUFFIX = ".recovery"
"""Unsaved edits go to ``MAP.json.recovery`` (not ``*.json``: never taken for a bundled map)."""


def schema_ref(path: Path) -> str:
    """The ``$schema`` value of a new map at ``path``: the schema file, relative to the map's folder."""
    try:
        return Path(os.path.relpath(SCHEMA_PATH, Path(path).resolve().parent)).as_posix()
    except ValueError:  # another drive (Windows)
        return SCHEMA_PATH.as_posix()


def new_document(path: Path, width: float = 300, height: float = 300) -> dict[str, Any]:
    """The document of a new, empty map at ``path`` (named after the file)."""
    return {"$schema": schema_ref(path), "name": Path(path).name.split(".")[0] or "map", "description": "",
            "arena": {"width": M.tidy(width), "height": M.tidy(height)}, "obstacles": []}


def load_document(path: Path) -> tuple[dict[str, Any], str]:
    """Read an existing map: -> (document as written, label for messages). Raises ``ScenarioError``
    when the file cannot be read, is not schema-valid, or has an ``obstacle_generator`` or
    ``obstacle_layouts`` (circles that vary: no one layout to drag). Checks beyond the schema (a circle outside the arena...) do not stop
    the editor: it shows them, so a broken map can be mended."""
    doc, label, _origin = read_source(Path(path))
    check_document(doc, label)
    for key in doc:
        if key.startswith("obstacle_"):  # obstacle_generator, obstacle_layouts: no one fixed layout
            raise ScenarioError(label, key, "the editor edits fixed obstacles, and this map varies them (to edit "
                                "one layout, put its circles under obstacles in a file of their own)")
    return doc, label


def state_of(doc: dict[str, Any]) -> M.MapState:
    """The editable part of a document."""
    arena = doc.get("arena", {})
    return M.MapState(width=arena.get("width", P.ArenaParams.width), height=arena.get("height", P.ArenaParams.height),
                      obstacles=M.circles(doc.get("obstacles", [])))


def with_state(doc: dict[str, Any], state: M.MapState) -> dict[str, Any]:
    """``doc`` with the arena and obstacles of ``state``; every other key, and the key order, kept."""
    out = dict(doc)
    arena = dict(doc.get("arena", {}))
    for key, value in (("width", state.width), ("height", state.height)):
        if float(arena.get(key, getattr(P.ArenaParams, key))) != float(value):
            arena[key] = value  # an unchanged number keeps its text (80 stays 80, 80.0 stays 80.0)
    if "arena" in doc or arena:
        out = _put(out, "arena", arena)
    if "obstacles" in doc or state.obstacles:
        out = _put(out, "obstacles", [{"x": x, "y": y, "radius": r} for x, y, r in state.obstacles])
    return out


def _put(doc: dict[str, Any], key: str, value: Any) -> dict[str, Any]:
    """Set ``key``: in place when present, else before the first key that comes after it in
    ``CANONICAL_ORDER`` (at the end when none does)."""
    if key in doc:
        doc[key] = value
        return doc
    rank = {k: n for n, k in enumerate(CANONICAL_ORDER)}
    mine = rank[key]
    out: dict[str, Any] = {}
    for k, v in doc.items():
        if key not in out and rank.get(k, len(rank)) > mine:
            out[key] = value
        out[k] = v
    out.setdefault(key, value)
    return out


def dumps(doc: dict[str, Any]) -> str:
    """The diff-friendly text of a document (see the module docstring)."""
    items = list(doc.items())
    lines = ["{"]
    for n, (key, value) in enumerate(items):
        if key == "obstacles" and isinstance(value, list) and value:
            text = "[\n" + ",\n".join("    " + json.dumps(o, ensure_ascii=False) for o in value) + "\n  ]"
        else:
            text = json.dumps(value, indent=2, ensure_ascii=False).replace("\n", "\n  ")
        lines.append(f"  {json.dumps(key, ensure_ascii=False)}: {text}" + ("," if n < len(items) - 1 else ""))
    lines.append("}")
    return "\n".join(lines) + "\n"


def save(path: Path, doc: dict[str, Any]) -> None:
    """Write ``doc`` to ``path`` atomically, after checking it against the schema (a failure
    there is a bug in the editor: nothing is written)."""
    from agents.fileio import atomic_write_text

    check_document(json.loads(dumps(doc)), str(path))
    atomic_write_text(path, dumps(doc))


def recovery_path(path: Path, own: Path | None = None) -> Path:
    """Where unsaved edits of ``path`` go: ``MAP.json.recovery``, or ``.recovery2``, ``3``... when
    that file exists and was not written by this session (``own``)."""
    n = 1
    while True:
        candidate = Path(f"{path}{RECOVERY_SUFFIX}{'' if n == 1 else n}")
        if not candidate.exists() or candidate == own:
            return candidate
        n += 1


def write_recovery(path: Path, doc: dict[str, Any], own: Path | None = None) -> Path:
    """Keep unsaved edits: write them to ``recovery_path(path, own)``; returns that path."""
    target = recovery_path(path, own)
    save(target, doc)
    return target
