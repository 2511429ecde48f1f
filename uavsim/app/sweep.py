"""Sweeps: many ordinary training runs over a grid of settings, scheduled by Ray Tune.

A sweep file (JSON) names the settings of its trials and their budget::

    {
      "name": "study",                       # the folder runs/sweeps/NAME/ (default: the file's stem)
      "episodes": 2000,                      # budget: episodes per trial
      "checkpoint_every": 50,                # optional (default 50): what a resume can lose at most
      "base": {"scenario": "simple"},        # optional: settings of every trial
      "arms": [                              # optional: named settings, each crossed with the grid
        {"name": "td3", "algo": "td3"},
        {"name": "mptd3-norm", "algo": "mptd3", "agent": {"grad_clip_mode": "norm"}}
      ],
      "grid": {"seed": [0, 1, 2], "env": {"capture_radius": [5, 10]}},   # optional: lists, crossed
      "evaluate": {"scenarios": ["simple", "complex"], "episodes": 1000, "seed": 12345},  # optional
      "resources": {"cpus_per_trial": 1, "max_concurrent": null},       # optional
      "tensorboard": true                    # optional (default true), as ``uavsim train``
    }

A *setting* has the keys ``algo`` (td3 | mptd3), ``seed``, ``scenario`` (bundled name or JSON
path, relative to the sweep file), ``noise``, ``env`` (the env's flat overrides, e.g.
``detect_walls``, ``k_T``, ``max_steps``), ``agent`` (agent config keys) and ``env_id`` (another
Gymnasium env). ``grid`` has the same shape with a non-empty list at every leaf; a trial is one
arm merged over ``base`` and one point of the grid's cross product. Errors name the file and the
JSON path (``study.json: grid.agent.batch_sise: unknown mptd3 config key``).

Each trial is the ordinary training run (``agents.train``) in ``runs/sweeps/NAME/TRIAL/`` with
the usual files (config.json, metrics.csv, checkpoint.pt, ...), named by its settings
(``ARM-s0``, or ``mptd3-batch_size128-s0`` without arms), and reports every episode to Tune.
Tune's own bookkeeping lives in ``runs/sweeps/NAME/tune/``. A trial resumes from its run
folder's checkpoint, so a sweep killed at any moment continues with ``uavsim sweep --resume
DIR`` and loses at most the episodes since each trial's last checkpoint. After each fit,
``summary.csv`` and ``summary.md`` list every trial (settings, progress, success).

Ray is imported inside the functions only: ``import uavsim.app.sweep`` stays Ray-free, so the
validation and the summary work without the ``sweep`` extra installed.
"""
from __future__ import annotations

import contextlib
import copy
import csv
import dataclasses
import io
import itertools
import json
import math
import os
import re
import shutil
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable

import gymnasium as gym

from agents.fileio import atomic_write_json, atomic_write_text

SWEEPS_ROOT = Path("runs") / "sweeps"
SPEC_FILE = "sweep.json"
"""The sweep file as given, copied into the sweep folder (what ``--resume`` reads)."""
LAUNCH_FILE = "launch.json"
"""The resources the sweep was started with (``--resume`` reuses them)."""
TUNE_DIR = "tune"
SUMMARY_CSV, SUMMARY_MD = "summary.csv", "summary.md"
DEFAULT_ENV_ID = "uavsim/Pursuit-v0"
SUCCESS_WINDOW = 100
"""Episodes in the summary's final success rate (as metrics.csv's success_rate)."""

TOP_KEYS = ("name", "episodes", "checkpoint_every", "base", "arms", "grid", "evaluate", "resources",
            "tensorboard", "description")
SETTING_KEYS = ("algo", "seed", "scenario", "noise", "env", "agent", "env_id")
ARM_KEYS = ("name",) + SETTING_KEYS
EVALUATE_KEYS = ("scenarios", "episodes", "seed", "noise")
RESOURCE_KEYS = ("cpus_per_trial", "max_concurrent")
_SCALAR_TYPES = {"algo": str, "seed": int, "scenario": str, "noise": bool, "env_id": str}
_NAME_OK = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.+=-]*$")


class SweepError(ValueError):
    """A sweep file that cannot be run; the message names the file and the JSON path."""


# --------------------------------------------------------------------------- the sweep file
@dataclass(frozen=True)
class Trial:
    """One training run of a sweep: its folder name, its arm (name without the seed) and settings."""

    name: str
    arm: str
    algo: str
    seed: int
    scenario: str | None
    noise: bool | None
    """None: the scenario's own setting."""
    env: dict[str, Any]
    agent: dict[str, Any]
    env_id: str

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "arm": self.arm, "algo": self.algo, "seed": self.seed, "scenario": self.scenario,
                "noise": self.noise, "env": dict(self.env), "agent": dict(self.agent), "env_id": self.env_id}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "Trial":
        return cls(**{k: d[k] for k in ("name", "arm", "algo", "seed", "scenario", "noise", "env", "agent", "env_id")})


@dataclass(frozen=True)
class Sweep:
    name: str
    episodes: int
    checkpoint_every: int
    trials: tuple[Trial, ...]
    evaluate: dict[str, Any] | None
    cpus_per_trial: float
    max_concurrent: int | None
    tensorboard: bool
    spec: dict[str, Any] = field(repr=False)
    """The file's JSON, scenario paths made absolute (what the sweep folder keeps)."""


def load_sweep(source: str | os.PathLike | dict[str, Any], *, label: str | None = None) -> Sweep:
    """Read and validate a sweep file (or dict); raises ``SweepError`` naming the JSON path."""
    base_dir = Path.cwd()
    if isinstance(source, dict):
        spec, label = copy.deepcopy(source), label or "sweep"
        default_name = None
    else:
        path = Path(source)
        label = label or str(path)
        try:
            spec = json.loads(path.read_text())
        except OSError as exc:
            raise SweepError(f"{label}: cannot read: {exc.strerror or exc}") from None
        except json.JSONDecodeError as exc:
            raise SweepError(f"{label}:{exc.lineno}:{exc.colno}: not valid JSON: {exc.msg}") from None
        base_dir, default_name = path.resolve().parent, path.stem
    if not isinstance(spec, dict):
        raise SweepError(f"{label}: the sweep must be a JSON object")

    def fail(where: str, problem: str) -> SweepError:
        return SweepError(f"{label}: {where}: {problem}" if where else f"{label}: {problem}")

    _unknown(spec, TOP_KEYS, "", fail)
    name = spec.get("name", default_name)
    if not isinstance(name, str) or not _NAME_OK.match(name):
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
        if "name" in arm and (not isinstance(arm["name"], str) or not _NAME_OK.match(arm["name"])):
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
    want = _SCALAR_TYPES[key]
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


def _check_trials(trials: list[Trial], origins: dict[str, dict[tuple, str]], fail) -> None:
    """Names unique; every agent config and every env builds. An error names the JSON path of the
    setting at fault (and the trial, where only the combination fails)."""
    seen: dict[str, Trial] = {}
    for t in trials:
        if t.name in seen:
            raise fail("arms", f"two trials get the same folder name {t.name!r}; give the arms distinct names "
                               f"(or vary the settings that differ in the grid)")
        seen[t.name] = t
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
        if t.env_id != DEFAULT_ENV_ID:
            if t.env or t.noise is not None or t.scenario is not None:
                raise fail(origin.get(("env_id",), "env_id"), f"scenario/noise/env settings are for "
                                                              f"{DEFAULT_ENV_ID} only, not {t.env_id}")
            continue
        if once("scenario", t.scenario, t.noise):
            try:
                _load_scenario(Trial(**{**t.__dict__, "env": {}}))
            except ValueError as exc:
                raise fail(origin.get(("scenario",), "scenario"), str(exc)) from None
        for key, value in t.env.items():
            if once("env", t.scenario, key, value):
                try:
                    _load_scenario(Trial(**{**t.__dict__, "env": {key: value}}))
                except ValueError as exc:
                    at = origin.get(("env", key), f"env.{key}") + origin.get(("index", "env", key), "")
                    raise fail(at, str(exc)) from None
        scenario = None
        if once("envs", t.scenario, t.noise, t.env):
            try:
                scenario = _load_scenario(t)
            except ValueError as exc:
                raise fail(f"trial {t.name}: env", str(exc)) from None
        if once("agents", t.algo, t.agent, t.scenario, t.env):
            try:
                agent_config(t, scenario or _load_scenario(t))
            except ValueError as exc:
                raise fail(f"trial {t.name}: agent", str(exc)) from None


def _penalty_placeholder(key: str, value: Any) -> dict[str, Any]:
    """Checking ``timeout_mode: fail`` on its own: its penalty comes from the scenario later."""
    return {"timeout_penalty": 1.0} if (key, value) == ("timeout_mode", "fail") else {}


def _load_scenario(t: Trial):
    from uavsim.scenario import load_scenario

    return load_scenario(t.scenario, **trial_settings(t))


# --------------------------------------------------------------------------- one trial
def trial_settings(t: Trial) -> dict[str, Any]:
    """The env settings the trial gives (``noise`` only when the sweep sets it)."""
    return {**({} if t.noise is None else {"noise": t.noise}), **t.env}


def trial_env(t: Trial):
    """The trial's ``(EnvChoice, env)``, built by the one env builder ``uavsim train`` uses."""
    from uavsim.app import runs

    pursuit = t.env_id == DEFAULT_ENV_ID
    choice = runs.choose_env(env_id=t.env_id, scenario=t.scenario if pursuit else None,
                             settings=trial_settings(t) if pursuit else None)
    return choice, runs.make_env(choice)


def agent_config(t: Trial, scenario: Any = None):
    """The trial's agent config; ``timeout_mode: fail`` without a ``timeout_penalty`` gets the
    scenario's k_T (Eq. 10's failure reward), as ``uavsim train`` does."""
    import agents

    values = dict(t.agent)
    if values.get("timeout_mode") == "fail" and values.get("timeout_penalty") is None and scenario is not None:
        values["timeout_penalty"] = float(scenario.reward.k_T)
    return agents.make_config(t.algo, values)


class EpisodeReporter(gym.Wrapper):
    """Calls ``report(metrics)`` at every episode's end, in the training loop's own thread.

    The trainer writes metrics.csv; this passes the same episode to Tune without a hook in the
    loop (``episode`` counts on from ``start_episode`` after a resume).
    """

    def __init__(self, env: gym.Env, report: Callable[[dict[str, Any]], None], start_episode: int = 0,
                 recent: Iterable[int] = ()) -> None:
        super().__init__(env)
        self._report = report
        self.episode = start_episode
        self._recent = list(recent)[-SUCCESS_WINDOW:]
        self._return = 0.0
        self._steps = 0

    def reset(self, **kwargs):
        self._return, self._steps = 0.0, 0
        return self.env.reset(**kwargs)

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._return += float(reward)
        self._steps += 1
        if terminated or truncated:
            self.episode += 1
            success = bool(info.get("is_success", False))
            self._recent = (self._recent + [int(success)])[-SUCCESS_WINDOW:]
            outcome = info.get("outcome") or ("terminated" if terminated else "timeout")
            self._report({"episode": self.episode, "return": self._return, "steps": self._steps,
                          "success": int(success), "success_rate": sum(self._recent) / len(self._recent),
                          "outcome": str(outcome)})
        return obs, reward, terminated, truncated, info


def run_trial(t: Trial, run_dir: str | os.PathLike, *, episodes: int, checkpoint_every: int = 50,
              evaluate: dict[str, Any] | None = None, sweep_name: str | None = None, tensorboard: bool = True,
              report: Callable[[dict[str, Any]], None] | None = None, threads: int | None = 1) -> dict[str, Any]:
    """Train (or resume) one trial in ``run_dir``, then its evaluations; no Ray needed.

    A run folder with a checkpoint resumes from it (metrics rows newer than the checkpoint are
    dropped by the trainer); one with metrics but no checkpoint yet (killed before the first
    save) starts over. Returns the final metrics (what the summary and Tune see last).
    """
    if threads:
        import torch

        torch.set_num_threads(max(1, int(threads)))
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    with _run_lock(run_dir):
        return _run_trial(t, run_dir, episodes=episodes, checkpoint_every=checkpoint_every, evaluate=evaluate,
                          sweep_name=sweep_name, tensorboard=tensorboard, report=report or (lambda metrics: None))


LOCK_FILE = ".trial.lock"
LOCK_WAIT_S = 300.0
"""How long a trial waits for a run folder that another process still trains: after a driver is
killed, its Ray workers can run on for some seconds; a resumed trial waits for them to end
(the trainer's own lock, ``.train.lock``, refuses at once instead of waiting)."""


@contextlib.contextmanager
def _run_lock(run_dir: Path):
    """An exclusive lock on the run folder for one trial's lifetime (released by the kernel when its
    process dies), so a stale worker and a resumed one never write the same files."""
    try:
        import fcntl
    except ImportError:  # not POSIX: no lock
        yield
        return
    with (run_dir / LOCK_FILE).open("a") as fh:
        deadline = time.monotonic() + LOCK_WAIT_S
        while True:
            try:
                fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except BlockingIOError:
                if time.monotonic() > deadline:
                    raise SweepError(f"{run_dir}: another process has trained this run for {LOCK_WAIT_S:.0f} s "
                                     "more; is the sweep running twice?") from None
                time.sleep(0.5)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def _run_trial(t: Trial, run_dir: Path, *, episodes: int, checkpoint_every: int, evaluate: dict[str, Any] | None,
               sweep_name: str | None, tensorboard: bool, report: Callable[[dict[str, Any]], None]) -> dict[str, Any]:
    import agents

    from uavsim.app import runs

    ckpt = run_dir / "checkpoint.pt"
    if ckpt.exists():  # as uavsim train --resume: the env of the map content it trained on
        agent, data = agents.resume_run(run_dir)
        start, recent = int(data["progress"]["episode"]), data["progress"].get("recent_success", [])
        run = dict(data.get("run", {}))
        env = runs.make_env(runs.choose_env(trained=run))
    else:
        for stale in ("metrics.csv", "config.json", "tb"):
            p = run_dir / stale
            if p.is_dir():
                shutil.rmtree(p)
            elif p.exists():
                p.unlink()
        choice, env = trial_env(t)
        config = agent_config(t, getattr(env.unwrapped, "scenario", None))
        agent = agents.agent_class(t.algo)(env.observation_space, env.action_space, config, seed=t.seed)
        data, start, recent = None, 0, []
        run = {"algo": t.algo, **(runs.run_record(choice, env))}
    run["sweep"] = {"name": sweep_name, "trial": t.name, "arm": t.arm}
    final: dict[str, Any] = {}
    try:
        if start < episodes:
            wrapped = EpisodeReporter(env, report, start_episode=start, recent=recent)
            result = agents.train(wrapped, agent, run_dir, episodes=episodes, seed=t.seed, run=run,
                                  checkpoint_every=checkpoint_every, resume_data=data, show_progress=False,
                                  tensorboard=tensorboard)
            final.update(episode=result.episodes, success_rate=result.success_rate, total_steps=result.total_steps)
    finally:
        env.close()
    for label, path in evaluate_trial(t, run_dir, evaluate).items() if evaluate else ():
        final[f"test_{label}"] = json.loads(Path(path).read_text())["success_rate"]
    return final


def eval_files(run_dir: str | os.PathLike, evaluate: dict[str, Any]) -> dict[str, tuple[str, Path]]:
    """label -> (scenario, ``eval-LABEL-sSEED.json``) for each test of ``evaluate``, named as
    ``uavsim evaluate`` names them (LABEL: the map's name, + "-noise" when the test has noise)."""
    from uavsim.scenario import load_scenario

    out = {}
    for scenario in evaluate["scenarios"]:
        noise = evaluate["noise"] if evaluate.get("noise") is not None else load_scenario(scenario).lidar.noise
        label = f"{Path(scenario).stem}{'-noise' if noise else ''}"
        out[label] = (scenario, Path(run_dir) / f"eval-{label}-s{evaluate['seed']}.json")
    return out


def evaluate_trial(t: Trial, run_dir: str | os.PathLike, evaluate: dict[str, Any],
                   threads: int | None = None) -> dict[str, Path]:
    """Test the final checkpoint's deterministic policy on each scenario of ``evaluate`` with
    ``uavsim evaluate``'s own function; result files already there (a resume) are kept."""
    from uavsim.app.train_cmd import evaluate_checkpoint

    out: dict[str, Path] = {}
    ckpt = Path(run_dir) / "checkpoint.pt"
    for label, (scenario, path) in eval_files(run_dir, evaluate).items():
        out[label] = path
        if path.exists() and json.loads(path.read_text()).get("episodes") == int(evaluate["episodes"]):
            continue
        evaluate_checkpoint(ckpt, scenario=scenario, episodes=int(evaluate["episodes"]), noise=evaluate.get("noise"),
                            seed=int(evaluate["seed"]), out=path, threads=threads, workers=1,
                            extra_meta={"sweep_trial": t.name})  # one process: the trial's own CPU
    return out


def _tune_trainable(config: dict[str, Any]) -> None:
    """What each Tune trial runs (in a Ray worker): ``run_trial`` reporting to Tune."""
    from ray import tune

    t = Trial.from_dict(config["trial"])
    s = config["sweep"]
    final = run_trial(t, Path(s["dir"]) / t.name, episodes=s["episodes"], checkpoint_every=s["checkpoint_every"],
                      evaluate=s["evaluate"], sweep_name=s["name"], tensorboard=s["tensorboard"],
                      report=tune.report, threads=max(1, int(s["cpus_per_trial"])))
    if final:
        tune.report({**final, "done": True})


def _trial_name(trial) -> str:
    return trial.config["trial"]["name"]


# --------------------------------------------------------------------------- the driver
def sweep_dir_for(sweep: Sweep, root: str | os.PathLike = SWEEPS_ROOT) -> Path:
    return (Path(root) / sweep.name).resolve()


def run_sweep(source: str | os.PathLike | dict[str, Any], *, root: str | os.PathLike = SWEEPS_ROOT,
              address: str | None = None, num_cpus: int | None = None, cpus_per_trial: float | None = None,
              max_concurrent: int | None = None, verbose: int = 1) -> Path:
    """Run every trial of a sweep file on Ray Tune; returns the sweep folder.

    ``address``: an existing Ray cluster (``ray.init(address=...)``; ``"auto"`` finds a local
    one); without it Ray starts in this process with ``num_cpus`` (default: all cores). Flags
    left None take the sweep file's ``resources``.
    """
    sweep = load_sweep(source)
    out = sweep_dir_for(sweep, root)
    if (out / SPEC_FILE).exists():
        raise SweepError(f"{out}: already holds sweep {sweep.name!r}; resume it with: uavsim sweep --resume {out}")
    out.mkdir(parents=True, exist_ok=True)
    launch = {"cpus_per_trial": cpus_per_trial or sweep.cpus_per_trial,
              "max_concurrent": max_concurrent or sweep.max_concurrent}
    atomic_write_json(out / SPEC_FILE, sweep.spec)
    atomic_write_json(out / LAUNCH_FILE, launch)
    _fit(sweep, out, address=address, num_cpus=num_cpus, restore=False, verbose=verbose, **launch)
    return out


def resume_sweep(sweep_dir: str | os.PathLike, *, address: str | None = None, num_cpus: int | None = None,
                 cpus_per_trial: float | None = None, max_concurrent: int | None = None, verbose: int = 1) -> Path:
    """Continue a sweep after any interruption: finished trials stay, the rest resume from their checkpoints."""
    out = Path(sweep_dir).resolve()
    if not (out / SPEC_FILE).is_file() or not (out / LAUNCH_FILE).is_file():
        raise SweepError(f"--resume {sweep_dir}: no {SPEC_FILE} and {LAUNCH_FILE} there "
                         "(not a sweep folder that uavsim sweep made)")
    sweep = load_sweep(out / SPEC_FILE)
    if sweep.name != out.name:
        sweep = load_sweep({**sweep.spec, "name": out.name}, label=str(out / SPEC_FILE))
    launch = {"cpus_per_trial": sweep.cpus_per_trial, "max_concurrent": sweep.max_concurrent}
    launch.update(json.loads((out / LAUNCH_FILE).read_text()))
    if cpus_per_trial:
        launch["cpus_per_trial"] = cpus_per_trial
    if max_concurrent:
        launch["max_concurrent"] = max_concurrent
    _fit(sweep, out, address=address, num_cpus=num_cpus, restore=True, verbose=verbose, **launch)
    return out


def _fit(sweep: Sweep, out: Path, *, address: str | None, num_cpus: int | None, restore: bool,
         cpus_per_trial: float, max_concurrent: int | None, verbose: int) -> None:
    import ray
    from ray import tune

    todo = [t for t in sweep.trials if not _trial_finished(out / t.name, sweep)]
    if not todo:
        print(f"{out}: all {len(sweep.trials)} trials finished", file=sys.stderr)
        write_summary(out, sweep)
        return
    started_ray = not ray.is_initialized()
    if started_ray:
        if address:
            ray.init(address=address, log_to_driver=verbose > 1)
        else:
            ray.init(num_cpus=num_cpus or os.cpu_count() or 1, include_dashboard=False, log_to_driver=verbose > 1)
    try:
        trainable = tune.with_resources(_tune_trainable, {"cpu": cpus_per_trial})
        tune_path = out / TUNE_DIR
        if restore and tune.Tuner.can_restore(str(tune_path)):
            tuner = tune.Tuner.restore(str(tune_path), trainable, resume_unfinished=True, resume_errored=True)
        else:
            if restore:  # killed before Tune saved its state: start over; run folders still resume
                shutil.rmtree(tune_path, ignore_errors=True)
            settings = {"dir": str(out), "name": sweep.name, "episodes": sweep.episodes,
                        "checkpoint_every": sweep.checkpoint_every, "evaluate": sweep.evaluate,
                        "tensorboard": sweep.tensorboard, "cpus_per_trial": cpus_per_trial}
            tuner = tune.Tuner(
                trainable,
                param_space={"trial": tune.grid_search([t.to_dict() for t in sweep.trials]), "sweep": settings},
                tune_config=tune.TuneConfig(max_concurrent_trials=max_concurrent, trial_name_creator=_trial_name,
                                            trial_dirname_creator=_trial_name),
                run_config=tune.RunConfig(name=TUNE_DIR, storage_path=str(out), verbose=verbose,
                                          failure_config=tune.FailureConfig(max_failures=2)))
        results = tuner.fit()
        errors = [r for r in results if r.error is not None]
        for r in errors:
            print(f"uavsim: trial {r.config['trial']['name']} failed: {r.error}", file=sys.stderr)
    finally:
        if started_ray:
            ray.shutdown()
        write_summary(out, sweep)


def _trial_finished(run_dir: Path, sweep: Sweep) -> bool:
    if _episodes_done(run_dir) < sweep.episodes:
        return False
    return not sweep.evaluate or all(p.exists() for _, p in eval_files(run_dir, sweep.evaluate).values())


def _episodes_done(run_dir: Path) -> int:
    """Episodes of the run that its checkpoint holds, as far as the folder shows without loading it:
    metrics.csv's last episode when the checkpoint was saved after that row, else 0 (unknown)."""
    metrics, ckpt = run_dir / "metrics.csv", run_dir / "checkpoint.pt"
    if not ckpt.exists() or not metrics.exists() or ckpt.stat().st_mtime_ns < metrics.stat().st_mtime_ns:
        return 0
    rows = _metric_rows(metrics)
    return int(rows[-1]["episode"]) if rows else 0


def _metric_rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as fh:
        return [r for r in csv.DictReader(fh) if r.get("episode", "").isdigit()]


# --------------------------------------------------------------------------- the summary table
SUMMARY_COLUMNS = ("trial", "arm", "algo", "seed", "scenario", "settings", "status", "episodes", "total_steps",
                   "success_last100", "wall_hours")


def summary_rows(sweep_dir: str | os.PathLike, sweep: Sweep | None = None) -> list[dict[str, Any]]:
    """One row per trial: settings, how far it got, its final training success and its test success rates."""
    sweep_dir = Path(sweep_dir)
    sweep = sweep or load_sweep(sweep_dir / SPEC_FILE)
    rows = []
    for t in sweep.trials:
        run_dir = sweep_dir / t.name
        metrics = _metric_rows(run_dir / "metrics.csv") if (run_dir / "metrics.csv").exists() else []
        done = _episodes_done(run_dir) if metrics else 0
        status = ("done" if _trial_finished(run_dir, sweep) else "training done, evaluating" if done >= sweep.episodes
                  else f"{len(metrics)}/{sweep.episodes} episodes" if metrics else "not started")
        last = metrics[-SUCCESS_WINDOW:]
        settings = {**trial_settings(t), **t.agent}
        row: dict[str, Any] = {
            "trial": t.name, "arm": t.arm, "algo": t.algo, "seed": t.seed,
            "scenario": Path(t.scenario).stem if t.scenario else t.env_id,
            "settings": " ".join(f"{k}={json.dumps(v)}" for k, v in settings.items()), "status": status,
            "episodes": len(metrics), "total_steps": int(metrics[-1]["total_steps"]) if metrics else 0,
            "success_last100": (sum(int(r["success"]) for r in last) / len(last)) if last else math.nan,
            "wall_hours": float(metrics[-1]["wall_time"]) / 3600 if metrics else 0.0,
        }
        for ev in sorted(run_dir.glob("eval-*.json")):
            try:
                row[f"test_{ev.stem[len('eval-'):]}"] = float(json.loads(ev.read_text())["success_rate"])
            except (ValueError, KeyError, OSError):
                continue
        rows.append(row)
    return rows


def write_summary(sweep_dir: str | os.PathLike, sweep: Sweep | None = None) -> list[dict[str, Any]]:
    """``summary.csv`` and ``summary.md`` in the sweep folder (rewritten after every fit)."""
    sweep_dir = Path(sweep_dir)
    rows = summary_rows(sweep_dir, sweep)
    columns = list(SUMMARY_COLUMNS) + sorted({k for r in rows for k in r} - set(SUMMARY_COLUMNS))
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=columns, lineterminator="\n")
    writer.writeheader()
    for r in rows:
        writer.writerow({k: _cell(r.get(k), csv_cell=True) for k in columns})
    atomic_write_text(sweep_dir / SUMMARY_CSV, buf.getvalue())
    unfinished = [r["trial"] for r in rows if r["status"] != "done"]
    lines = [f"# Sweep {sweep_dir.name}", "",
             f"{len(rows) - len(unfinished)} of {len(rows)} trials done. "
             "success_last100: training success over the trial's last 100 episodes; "
             "test_*: success rate of `uavsim evaluate` files (deterministic policy, final checkpoint).", ""]
    if unfinished:
        lines += [f"Unfinished: {', '.join(unfinished)}. Resume with:", "",
                  f"    uavsim sweep --resume {_shown_path(sweep_dir)}", ""]
    lines += ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    lines += ["| " + " | ".join(_cell(r.get(k)) for k in columns) + " |" for r in rows]
    atomic_write_text(sweep_dir / SUMMARY_MD, "\n".join(lines) + "\n")
    return rows


def _shown_path(p: Path) -> str:
    try:
        return str(p.resolve().relative_to(Path.cwd()))
    except ValueError:
        return str(p)


def _cell(value: Any, csv_cell: bool = False) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        if math.isnan(value):
            return "" if csv_cell else "–"
        return repr(value) if csv_cell else f"{value:.3f}"
    return str(value)
