"""Reading and validating a sweep file, and expanding it into its trials."""
from __future__ import annotations

import copy
import dataclasses
import itertools
import json
import os
import re
from pathlib import Path
from typing import Any, Callable, Iterable

from uavsim.app.sweep.model import (
    DEFAULT_ENV_ID, TOP_KEYS, SETTING_KEYS, ARM_KEYS, EVALUATE_KEYS, RESOURCE_KEYS, SCALAR_TYPES, NAME_OK,
    SweepError, Trial, Sweep, trial_scenario, agent_config)


def load_sweep(source: str | os.PathLike | dict[str, Any], *, label: str | None = None) -> Sweep:
    """Read and validate a sweep file (or dict); raises ``SweepError`` naming the JSON path."""
    spec, label, base_dir, default_name = _read_spec(source, label)
    if not isinstance(spec, dict):
        raise SweepError(f"{label}: the sweep must be a JSON object")

    def fail(where: str, problem: str) -> SweepError:
        return SweepError(f"{label}: {where}: {problem}" if where else f"{label}: {problem}")

    _unknown(spec, TOP_KEYS, "", fail)
    name = spec.get("name", default_name)
    if not isinstance(name, str) or not NAME_OK.match(name):
        raise fail("name", f"must be a folder name (letters, digits, _ . + = -), got {name!r}")
    episodes = _int(spec.get("episodes"), "episodes", 1, fail, required=True)
    checkpoint_every = _int(spec.get("checkpoint_every", 50), "checkpoint_every", 1, fail)
    tensorboard = spec.get("tensorboard", True)
    if not isinstance(tensorboard, bool):
        raise fail("tensorboard", f"expected true or false, got {tensorboard!r}")

    base = spec.get("base", {})
    _check_setting(base, "base", fail, base_dir)
    arms = spec.get("arms")
    if arms is None:
        arms = [{}]
    elif not isinstance(arms, list) or not arms:
        raise fail("arms", "must be a non-empty list of settings (or left out)")
    for i, arm in enumerate(arms):
        _check_setting(arm, f"arms[{i}]", fail, base_dir, keys=ARM_KEYS)
        if "name" in arm and (not isinstance(arm["name"], str) or not NAME_OK.match(arm["name"])):
            raise fail(f"arms[{i}].name", f"must be a folder name (letters, digits, _ . + = -), got {arm['name']!r}")
    named = [("name" in a) for a in arms]
    if any(named) and not all(named):
        raise fail(f"arms[{named.index(False)}].name", "missing (name every arm, or none)")
    grid = spec.get("grid", {})
    axes = _grid_axes(grid, fail, base_dir)

    evaluate = spec.get("evaluate")
    if evaluate is not None:
        evaluate = _check_evaluate(evaluate, fail, base_dir)
    resources = spec.get("resources", {})
    if not isinstance(resources, dict):
        raise fail("resources", "must be an object")
    _unknown(resources, RESOURCE_KEYS, "resources", fail)
    cpus = resources.get("cpus_per_trial", 1)
    if isinstance(cpus, bool) or not isinstance(cpus, (int, float)) or not cpus > 0:
        raise fail("resources.cpus_per_trial", f"must be a number > 0, got {cpus!r}")
    max_concurrent = resources.get("max_concurrent")
    if max_concurrent is not None:
        max_concurrent = _int(max_concurrent, "resources.max_concurrent", 1, fail)

    trials, origins = _expand(base, arms, axes, fail)
    _check_trials(trials, origins, fail)
    resolved = copy.deepcopy(spec)
    resolved["name"] = name
    resolved.update({k: v for k, v in (("base", base), ("arms", spec.get("arms")), ("grid", grid)) if k in spec})
    if evaluate is not None:
        resolved["evaluate"] = evaluate
    return Sweep(name=name, episodes=episodes, checkpoint_every=checkpoint_every, trials=tuple(trials),
                 evaluate=evaluate, cpus_per_trial=float(cpus), max_concurrent=max_concurrent,
                 tensorboard=tensorboard, spec=resolved)


def _read_spec(source: str | os.PathLike | dict[str, Any], label: str | None) -> tuple[Any, str, Path, str | None]:
    """The sweep's JSON, its label in errors, the folder its paths are relative to, and its default name."""
    base_dir = Path.cwd()
    if isinstance(source, dict):
        spec, label = copy.deepcopy(source), label or "sweep"
        default_name = None
    else:
        path = Path(source)
        label = label or str(path)
        from agents.fileio import UserFileError, read_user_text

        try:  # a regular file of at most 64 MiB (a FIFO would block, a huge file fill memory)
            text = read_user_text(path)
        except UserFileError as exc:
            raise SweepError(f"{label}: {exc.problem}") from None
        try:
            spec = json.loads(text)
        except json.JSONDecodeError as exc:
            raise SweepError(f"{label}:{exc.lineno}:{exc.colno}: not valid JSON: {exc.msg}") from None
        except RecursionError:
            raise SweepError(f"{label}: JSON nested too deep to read (thousands of levels)") from None
        base_dir, default_name = path.resolve().parent, path.stem
    return spec, label, base_dir, default_name


def _unknown(d: dict, known: Iterable[str], where: str, fail) -> None:
    for key in d:
        if key not in known:
            hint = _close(key, known)
            raise fail(f"{where}.{key}" if where else key,
                       f"unknown key{f' (did you mean {hint!r}?)' if hint else ''}; known: {', '.join(known)}")


def _close(key: str, known: Iterable[str]) -> str | None:
    import difflib

    match = difflib.get_close_matches(key, list(known), n=1, cutoff=0.7)
    return match[0] if match else None


def _int(value: Any, where: str, low: int, fail, required: bool = False) -> int:
    if value is None and required:
        raise fail(where, "missing (the budget: episodes per trial)" if where == "episodes" else "missing")
    if isinstance(value, float) and value.is_integer():
        value = int(value)
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise fail(where, f"must be an integer >= {low}, got {value!r}")
    return value


def _scenario_path(value: str, base_dir: Path) -> str:
    """A bundled name stays a name; a JSON path is made absolute (trials run in other folders)."""
    if value.endswith(".json") or "/" in value or os.sep in value:
        p = Path(value)
        if not p.is_absolute():
            p = base_dir / p if (base_dir / p).exists() or not p.exists() else p.resolve()
        return str(p.resolve())
    return value


def _check_value(key: str, value: Any, where: str, fail, base_dir: Path) -> Any:
    if key in ("env", "agent"):
        if not isinstance(value, dict):
            raise fail(where, f"must be an object of {'env overrides' if key == 'env' else 'agent config keys'}")
        return value
    want = SCALAR_TYPES[key]
    ok = isinstance(value, want) and not (want is int and isinstance(value, bool))
    if not ok:
        raise fail(where, f"expected {want.__name__}, got {value!r}")
    if key == "seed" and value < 0:
        raise fail(where, f"must be >= 0, got {value}")
    return _scenario_path(value, base_dir) if key == "scenario" else value


def _check_setting(setting: Any, where: str, fail, base_dir: Path, keys: tuple[str, ...] = SETTING_KEYS) -> None:
    if not isinstance(setting, dict):
        raise fail(where, "must be an object")
    _unknown(setting, keys, where, fail)
    for key in list(setting):
        if key != "name":
            setting[key] = _check_value(key, setting[key], f"{where}.{key}", fail, base_dir)


def _grid_axes(grid: Any, fail, base_dir: Path) -> list[tuple[tuple[str, ...], list[Any]]]:
    """``grid`` as ((key,) or (env|agent, key), values) axes, seed first (so every arm's first seeds run first)."""
    if not isinstance(grid, dict):
        raise fail("grid", "must be an object whose leaves are lists of values")
    _unknown(grid, SETTING_KEYS, "grid", fail)
    axes: list[tuple[tuple[str, ...], list[Any]]] = []
    for key, value in grid.items():
        if key in ("env", "agent"):
            if not isinstance(value, dict):
                raise fail(f"grid.{key}", "must be an object whose values are lists")
            for sub, values in value.items():
                axes.append(((key, sub), _axis(values, f"grid.{key}.{sub}", fail)))
        else:
            values = _axis(value, f"grid.{key}", fail)
            axes.append(((key,), [_check_value(key, v, f"grid.{key}[{i}]", fail, base_dir)
                                  for i, v in enumerate(values)]))
    axes.sort(key=lambda a: a[0] != ("seed",))
    return axes


def _axis(values: Any, where: str, fail) -> list[Any]:
    if not isinstance(values, list):
        raise fail(where, f"a grid axis must be a list of values, got {values!r}")
    if not values:
        raise fail(where, "empty list (a grid axis needs at least one value)")
    return values


def _check_evaluate(ev: Any, fail, base_dir: Path) -> dict[str, Any]:
    if not isinstance(ev, dict):
        raise fail("evaluate", "must be an object")
    _unknown(ev, EVALUATE_KEYS, "evaluate", fail)
    scenarios = ev.get("scenarios")
    if not isinstance(scenarios, list) or not scenarios or not all(isinstance(s, str) for s in scenarios):
        raise fail("evaluate.scenarios", f"must be a non-empty list of scenario names or paths, got {scenarios!r}")
    noise = ev.get("noise")
    if noise is not None and not isinstance(noise, bool):
        raise fail("evaluate.noise", f"expected true, false or null (the test map's own setting), got {noise!r}")
    return {"scenarios": [_scenario_path(s, base_dir) for s in scenarios],
            "episodes": _int(ev.get("episodes", 1000), "evaluate.episodes", 1, fail),
            "seed": _int(ev.get("seed", 12345), "evaluate.seed", 0, fail), "noise": noise}


def _merge(*settings: dict[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {"env": {}, "agent": {}}
    for s in settings:
        for key, value in s.items():
            if key in ("env", "agent"):
                out[key].update(value)
            elif key != "name":
                out[key] = value
    return out


def _fmt_value(value: Any) -> str:
    if isinstance(value, bool):
        return "on" if value else "off"
    if isinstance(value, float) and value.is_integer():
        value = int(value)
    text = Path(value).stem if isinstance(value, str) and value.endswith(".json") else str(value)
    return re.sub(r"[^A-Za-z0-9_.+=-]+", "_", text).strip("_") or "x"


def _expand(base: dict, arms: list[dict], axes: list, fail) -> tuple[list[Trial], dict[str, dict[tuple, str]]]:
    """The trials, and for each the JSON path each of its settings came from (for error messages)."""
    keys = [k for k, _ in axes]
    varying = [k for k, values in axes if len(values) > 1 and k != ("seed",)]
    trials, origins = [], {}
    for point in itertools.product(*(range(len(values)) for _, values in axes)) if axes else [()]:
        combo: dict[str, Any] = {"env": {}, "agent": {}}
        where: dict[tuple, str] = {}
        for key, (_, values), j in zip(keys, axes, point):
            if len(key) == 2:
                combo[key[0]][key[1]] = values[j]
            else:
                combo[key[0]] = values[j]
            where[key] = f"grid.{'.'.join(key)}"
            where[("index",) + key] = f"[{j}]"
        for i, arm in enumerate(arms):
            for key in _origins(arm, ""):
                if key in keys:
                    raise fail(f"arms[{i}].{'.'.join(key)}", f"also a grid axis (grid.{'.'.join(key)}); "
                                                             "set it in one place")
            s = _merge(base, arm, combo)
            origin = {**_origins(base, "base"), **_origins(arm, f"arms[{i}]"), **where}
            algo = s.get("algo", "mptd3")
            parts = [arm["name"]] if "name" in arm else [algo]
            for key in varying:
                if key == ("algo",) and "name" not in arm:
                    continue
                value = combo[key[0]][key[1]] if len(key) == 2 else combo[key[0]]
                parts.append(("" if key == ("scenario",) else key[-1]) + _fmt_value(value))
            arm_name = "-".join(parts)
            seed = s.get("seed", 0)
            env_id = s.get("env_id", DEFAULT_ENV_ID)
            pursuit = env_id == DEFAULT_ENV_ID
            t = Trial(name=f"{arm_name}-s{seed}", arm=arm_name, algo=algo, seed=seed,
                      scenario=s.get("scenario", "simple") if pursuit else s.get("scenario"),
                      noise=s.get("noise"), env=s["env"], agent=s["agent"], env_id=env_id)
            trials.append(t)
            origins.setdefault(t.name, origin)
    return trials, origins


def _origins(setting: dict[str, Any], prefix: str) -> dict[tuple, str]:
    out: dict[tuple, str] = {}
    for key, value in setting.items():
        if key in ("env", "agent"):
            out.update({(key, sub): f"{prefix}.{key}.{sub}" for sub in value})
        elif key != "name":
            out[(key,)] = f"{prefix}.{key}"
    return out


def _check_names(trials: list[Trial], fail) -> None:
    seen: dict[str, Trial] = {}
    for t in trials:
        if t.name in seen:
            raise fail("arms", f"two trials get the same folder name {t.name!r}; give the arms distinct names "
                               f"(or vary the settings that differ in the grid)")
        seen[t.name] = t


def _check_trials(trials: list[Trial], origins: dict[str, dict[tuple, str]], fail) -> None:
    """Names unique; every agent config and every env builds. An error names the JSON path of the
    setting at fault (and the trial, where only the combination fails)."""
    _check_names(trials, fail)
    import agents

    checked: set[str] = set()

    def once(*key: Any) -> bool:
        text = json.dumps(key, sort_keys=True, default=str)
        if text in checked:
            return False
        checked.add(text)
        return True

    for t in trials:
        origin = origins.get(t.name, {})
        algo_at = origin.get(("algo",), "algo")
        if once("algo", t.algo):
            try:
                agents.make_config(t.algo, {})
            except ValueError as exc:
                raise fail(algo_at, str(exc).removeprefix("algo: ")) from None
        _check_agent_keys(t, origin, once, fail)
        if t.env_id != DEFAULT_ENV_ID:
            if t.env or t.noise is not None or t.scenario is not None:
                raise fail(origin.get(("env_id",), "env_id"), f"scenario/noise/env settings are for "
                                                              f"{DEFAULT_ENV_ID} only, not {t.env_id}")
            continue
        if once("scenario", t.scenario, t.noise):
            try:
                trial_scenario(Trial(**{**t.__dict__, "env": {}}))
            except ValueError as exc:
                raise fail(origin.get(("scenario",), "scenario"), str(exc)) from None
        for key, value in t.env.items():
            if once("env", t.scenario, key, value):
                try:
                    trial_scenario(Trial(**{**t.__dict__, "env": {key: value}}))
                except ValueError as exc:
                    at = origin.get(("env", key), f"env.{key}") + origin.get(("index", "env", key), "")
                    raise fail(at, str(exc)) from None
        scenario = None
        if once("envs", t.scenario, t.noise, t.env):
            try:
                scenario = trial_scenario(t)
            except ValueError as exc:
                raise fail(f"trial {t.name}: env", str(exc)) from None
        if once("agents", t.algo, t.agent, t.scenario, t.env):
            try:
                agent_config(t, scenario or trial_scenario(t))
            except ValueError as exc:
                raise fail(f"trial {t.name}: agent", str(exc)) from None


def _check_agent_keys(t: Trial, origin: dict[tuple, str], once: Callable[..., bool], fail) -> None:
    """Every agent config key of the trial is known to its algo and takes its value."""
    import agents

    known = {f.name for f in dataclasses.fields(agents.make_config(t.algo, {}))}
    for key, value in t.agent.items():
        at = origin.get(("agent", key), f"agent.{key}")
        if key not in known:
            hint = _close(key, sorted(known))
            raise fail(at, f"unknown {t.algo} config key{f' (did you mean {hint!r}?)' if hint else ''}; "
                           f"known: {', '.join(sorted(known))}")
        if once("agent", t.algo, key, value):
            try:
                agents.make_config(t.algo, {key: value, **_penalty_placeholder(key, value)})
            except ValueError as exc:
                at += origin.get(("index", "agent", key), "")
                raise fail(at, f"{str(exc).removeprefix(f'{key}: ')} ({t.algo}, trial {t.name})") from None


def _penalty_placeholder(key: str, value: Any) -> dict[str, Any]:
    """Checking ``timeout_mode: fail`` on its own: its penalty comes from the scenario later."""
    return {"timeout_penalty": 1.0} if (key, value) == ("timeout_mode", "fail") else {}
