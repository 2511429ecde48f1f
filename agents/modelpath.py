"""Trained models by name: ``agents.load_policy("mptd3-simple")``. Torch-free.

A model is a folder ``NAME/`` holding ``actor.pt`` (an exported actor) or ``checkpoint.pt`` (a
training checkpoint). A name is looked up, first place first, in:

1. the folders of the ``UAVSIM_MODEL_PATH`` environment variable (``os.pathsep``-separated);
2. the folders registered in this process with ``add_model_dir`` (an application adds its own
   shipped models when it is imported);
3. the folders that installed packages declare under the entry-point group ``agents.model_dirs``
   (an object that is a folder, a list of folders, or a callable returning either), so names work
   in a fresh interpreter that imported nothing but ``agents``.

This module is the one implementation of that order; applications add folders, they do not
search themselves. A folder may also hold ``aliases.json`` (``ALIASES_FILE``): old names that keep
working after a model was renamed, each resolved to its new name with a ``FutureWarning``. ``resolve`` turns a bare name (no directory part, not a ``.pt`` file, no file
of that name) into its policy file; anything else is returned as given.
"""
from __future__ import annotations

import difflib
import os
import warnings
from pathlib import Path
from typing import Any, Iterable

MODEL_PATH_VAR = "UAVSIM_MODEL_PATH"
ENTRY_POINT_GROUP = "agents.model_dirs"
POLICY_FILES = ("actor.pt", "checkpoint.pt")
ALIASES_FILE = "aliases.json"
"""``{"old-name": {"now": "new-name", "why": "what the new name says"}}`` in a models folder."""

_registered: list[Path] = []


class UnknownModelError(ValueError):
    """A bare name that is no file and no model in any searched folder."""

    def __init__(self, name: str, message: str, names: list[str], dirs: list[Path]) -> None:
        super().__init__(message)
        self.name, self.names, self.dirs = name, names, dirs


def add_model_dir(path: str | os.PathLike) -> None:
    """Search ``path`` for models (after ``UAVSIM_MODEL_PATH``), once however often it is added."""
    path = Path(path)
    if path not in _registered:
        _registered.append(path)


def _as_dirs(value: Any) -> list[Path]:
    if callable(value):
        value = value()
    if isinstance(value, (str, os.PathLike)):
        return [Path(value)]
    return [Path(v) for v in value or ()]


def _entry_point_dirs() -> list[Path]:
    from importlib.metadata import entry_points

    found: list[Path] = []
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        try:
            found += _as_dirs(ep.load())
        except Exception as exc:  # a broken plugin must not hide the other folders
            warnings.warn(f"{ENTRY_POINT_GROUP} entry point {ep.name!r} ({ep.value}) failed: {exc}", stacklevel=3)
    return found


def model_dirs(plugins: bool = True) -> list[Path]:
    """Where models are looked for, in order, each folder once (``plugins`` False: without the
    entry points' folders, whose loading imports their packages)."""
    env = [Path(p) for p in os.environ.get(MODEL_PATH_VAR, "").split(os.pathsep) if p]
    out: list[Path] = []
    seen: set[str] = set()
    for d in [*env, *_registered, *(_entry_point_dirs() if plugins else ())]:
        key = os.path.normcase(os.path.abspath(d))
        if key not in seen:
            seen.add(key)
            out.append(d)
    return out


def policy_file(folder: Path) -> Path | None:
    """``folder``'s actor.pt, else its checkpoint.pt; None when it has neither."""
    for name in POLICY_FILES:
        if (folder / name).is_file():
            return folder / name
    return None


class ModelPathError(ValueError):
    """A model folder whose policy file lies outside the folder it was found in (a symbolic link)."""


def escape_problem(folder: Path, path: Path) -> str | None:
    """Why the policy file ``path`` of a model in ``folder`` (a models folder) is refused: after
    following symbolic links it lies outside ``folder``; None when it lies inside."""
    root, real = os.path.realpath(folder), os.path.realpath(path)
    if os.path.commonpath([root, real]) == root:
        return None
    return (f"{path} leads to {real}, outside the models folder {folder} (a symbolic link): a name only loads "
            f"the files inside its folder; copy the model into {folder} instead of linking it, or put the "
            f"folder that holds it on {MODEL_PATH_VAR} (and remove the link)")


def _checked(folder: Path, path: Path, name: str) -> Path:
    problem = escape_problem(folder, path)
    if problem is not None:
        raise ModelPathError(f"model {name!r}: {problem}")
    return path


def model_names(dirs: Iterable[Path] | None = None) -> list[str]:
    """Every model found, first place first (a name found twice: the first one counts; a folder
    whose policy file leads outside its models folder is not a model)."""
    names: list[str] = []
    for d in model_dirs() if dirs is None else dirs:
        if d.is_dir():
            for sub in sorted(d.iterdir()):
                path = policy_file(sub) if sub.is_dir() else None
                if path is not None and escape_problem(d, path) is None and sub.name not in names:
                    names.append(sub.name)
    return names


def find_model(name: str) -> Path | None:
    """The policy file of the model ``name``; None when there is none; ``ModelPathError`` when it
    leads outside the models folder it is in (``escape_problem``). The entry points are
    loaded only when the other folders do not have it (a name on ``UAVSIM_MODEL_PATH`` imports
    nothing more). An old name (``alias``) gives its new name's file, with a ``FutureWarning``."""
    for plugins in (False, True):
        for d in model_dirs(plugins):
            path = policy_file(d / name)
            if path is not None:
                return _checked(d, path, name)
    renamed = alias(name)
    if renamed is not None:
        warnings.warn(alias_message(name, *renamed), FutureWarning, stacklevel=2)
        for d in model_dirs():
            path = policy_file(d / renamed[0])
            if path is not None:
                return _checked(d, path, renamed[0])
    return None


def aliases(dirs: Iterable[Path] | None = None) -> dict[str, tuple[str, str]]:
    """Old model names still accepted: old -> (new name, why), from each folder's ``aliases.json``
    (first folder first). A file that cannot be read is skipped with a warning."""
    from agents.fileio import parse_user_json, read_user_text

    found: dict[str, tuple[str, str]] = {}
    for d in model_dirs() if dirs is None else dirs:
        f = Path(d) / ALIASES_FILE
        if not f.is_file():
            continue
        try:
            data = parse_user_json(read_user_text(f, max_bytes=1 << 20), f)  # a regular file, <= 1 MiB, parseable
            items = {str(old): (str(v["now"]), str(v.get("why", ""))) for old, v in data.items()}
            bad = next((new for new, _ in items.values() if not looks_like_name(new)), None)
            if bad is not None:
                raise ValueError(f"{bad!r} is not a model name")
        except (OSError, ValueError, AttributeError, KeyError, TypeError) as exc:
            warnings.warn(f"{f}: not a readable {ALIASES_FILE} ({getattr(exc, 'problem', exc)}); its old names are not known", stacklevel=2)
            continue
        for old, new in items.items():
            found.setdefault(old, new)
    return found


def alias(name: str) -> tuple[str, str] | None:
    """(new name, why) when ``name`` is an old name of a model that exists no more under it."""
    return aliases().get(name)


def alias_message(name: str, new: str, why: str = "") -> str:
    return (f"model name {name!r} is deprecated: use {new!r}" + (f" ({why})" if why else "")
            + "; the old name will stop working in a future release")


def looks_like_name(text: str) -> bool:
    """A bare model name: no directory part and not a ``.pt`` file."""
    return (bool(text) and text not in (".", "..") and os.sep not in text and "/" not in text
            and not text.endswith(".pt"))


def unknown_model_message(name: str, see: str = "") -> str:
    """"NAME: no such file, and no model of that name; did you mean ...? (models: ...; looked in: ...)"."""
    dirs = model_dirs()
    names = model_names(dirs)
    close = difflib.get_close_matches(name, names, n=1, cutoff=0.5)
    hint = f"; did you mean {close[0]!r}?" if close else ""
    listing = ", ".join(names) if names else "none found"
    where = ", ".join(map(str, dirs)) if dirs else f"no folders: set {MODEL_PATH_VAR}"
    return f"{name}: no such file, and no model of that name{hint} (models: {listing}; looked in: {where}{see})"


def resolve(policy: str | os.PathLike, see: str = "") -> str | os.PathLike:
    """``policy`` as given when it exists or looks like a path; the model's policy file for a model
    name; ``UnknownModelError`` (a ValueError: "did you mean", the names, the folders) otherwise."""
    text = os.fspath(policy)
    if os.path.lexists(text) or not looks_like_name(text):
        return policy
    path = find_model(text)
    if path is None:
        dirs = model_dirs()
        raise UnknownModelError(text, unknown_model_message(text, see), model_names(dirs), dirs)
    return path
