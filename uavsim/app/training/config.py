"""How ``uavsim train`` resolves a new run's settings: ``--config FILE`` (an agent config JSON or
a run's own ``config.json``), the env (``training_env``) and the evaluation (``eval_spec``).

Two kinds of config file are read:

* an agent config: a JSON object of ``TD3Config`` / ``MPTD3Config`` keys, e.g. ``{"batch_size": 128}``;
* a run config, as every run writes it (``RUN/config.json``): the agent config under
  ``agent_config``, beside the run's own keys (``RUN_KEYS``). Those are the defaults of the
  flags: ``algo`` (--algo), ``env_id`` (--env), the map it trained on (``scenario_dict``, the
  content, named by ``scenario``: --scenario), ``env_settings`` (--env-kwargs, --noise),
  ``seed``, ``episodes``, ``checkpoint_every`` and the evaluation's ``eval_*`` keys. A flag given
  on the command line wins; ``--set`` overrides single agent keys. With the same seed, training
  from a run's config.json repeats that run's episodes.

A file counts as a run config when it has ``agent_config`` or any run key. Agent keys may also
stand at the top level of a run config (the flat form). An unknown key is an error naming the
file and the key, with "did you mean".
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from uavsim.app import envs
from uavsim.app.envs import DEFAULT_ENV

RUN_KEYS = {
    "algo": str, "env_id": str, "scenario": (str, type(None)), "noise": bool, "env_settings": dict,
    "scenario_dict": (dict, type(None)), "scenario_hash": (str, type(None)), "seed": int, "episodes": int,
    "checkpoint_every": int, "eval_every": int, "eval_episodes": int, "eval_seed": int,
    "eval_scenario": (str, type(None)), "sweep": (dict, type(None)),
}
"""The keys of a run's config.json besides ``agent_config``, and their JSON types. ``noise`` and
``scenario_hash`` describe ``scenario_dict`` (which already holds them); ``sweep`` says which
sweep trial the run was: both are accepted and not used."""
LOW = {"episodes": 1, "checkpoint_every": 0, "eval_every": 0, "eval_episodes": 1}
DEFAULT_EVAL_EPISODES = 20
EVAL_SEED = 1_000_000
"""= ``agents.evalcb.DEFAULT_SEED`` (not imported here: agents.evalcb imports torch)."""
TRAIN_NOTES = """\
evaluation during training (like Stable-Baselines3's EvalCallback; off unless --eval-every N):
  uavsim train --eval-every 50 --eval-episodes 20 --eval-scenario complex
  every 50 episodes, 20 deterministic test episodes on the complex map (with the training's env
  settings). Test episode i is reset with seed 1000000 + i, so every evaluation flies the same
  episodes, and the training episodes are the same as without evaluation. RUN/evaluations.csv gets
  one row per evaluation (episode, total_steps, episodes, success_rate = the capture rate,
  tracking_rate = 1 - collision - out of bounds, mean_return, std_return, mean_steps, best);
  RUN/best.pt is the actor of the best one (capture rate, then mean return),
  beside the last one in checkpoint.pt, and goes wherever a checkpoint does (uavsim evaluate,
  record, watch): uavsim evaluate RUN/best.pt --scenario complex --episodes 20 --seed 1000000
  (+ the training's --env-kwargs) repeats its row. TensorBoard: eval/success_rate,
  eval/tracking_rate, eval/mean_return, eval/mean_steps beside the training's
  episode/success_rate. A resumed run keeps its evaluations and its best.pt.

reusing a run's settings (its config.json: agent config, algo, map, env settings, seed, episodes):
  uavsim train --config runs/A/config.json --out runs/B            the same run again: the same episodes
  uavsim train --config runs/A/config.json --seed 1 --out runs/A1  another seed, all else as in A

the progress bar's eta: the env steps still to take (episodes left x the mean length of the recent
episodes) at the speed measured since the warm-up ended; during the warm-up it says "warm-up"."""


@dataclass
class ConfigFile:
    path: str
    agent: dict[str, Any] = field(default_factory=dict)
    """Agent config values (checked against the algorithm's config)."""
    run: dict[str, Any] = field(default_factory=dict)
    """The run keys the file gives (empty for an agent config)."""

    @property
    def is_run(self) -> bool:
        return bool(self.run)

    def trained(self) -> dict[str, Any]:
        """The env part, as ``uavsim.app.envs.choose_env(trained=...)`` reads a run record."""
        return {k: self.run[k] for k in ("env_id", "scenario", "scenario_dict", "noise") if k in self.run}

    def override_items(self) -> list[str]:
        """The agent values as ``--set`` items (JSON round-trips every value exactly)."""
        return [f"{k}={json.dumps(v)}" for k, v in self.agent.items()]


def _problem(path: str, where: str, message: str) -> ValueError:
    return ValueError(f"{path}: {where}: {message}")


def read_config_file(path: str | Path, algo: str | None = None) -> ConfigFile:
    """The file at ``path``, checked (``algo``: the --algo flag; None: the file's own, else mptd3)."""
    import dataclasses

    from agents import registry
    from agents.fileio import read_json_object
    from uavsim.scenario.errors import unknown_key_problem

    path = str(path)
    data = read_json_object(path, "a config must be a JSON object (agent config keys, or a run's config.json)")
    file_algo = data.get("algo")
    if file_algo is not None and file_algo not in registry.algorithm_names():
        known = ", ".join(registry.algorithm_names())
        raise _problem(path, "algo", f"unknown algorithm {file_algo!r} (known: {known})")
    algo = algo or file_algo or "mptd3"
    agent_keys = sorted(f.name for f in dataclasses.fields(registry.config_class(algo)))
    nested = data.get("agent_config", {})
    if not isinstance(nested, dict):
        raise _problem(path, "agent_config", "must be an object of agent config keys")
    out = ConfigFile(path)
    is_run = "agent_config" in data or any(k in RUN_KEYS for k in data)
    for key, value in data.items():
        if key == "agent_config":
            continue
        if key in RUN_KEYS:
            out.run[key] = _run_value(path, key, value)
        elif key in agent_keys:
            if key in nested:
                raise _problem(path, key, "given both at the top level and in agent_config; give it once")
            out.agent[key] = value
        elif is_run:
            raise _problem(path, key, unknown_key_problem(key, sorted([*agent_keys, *RUN_KEYS, "agent_config"]),
                                                           "config key"))
        else:  # an agent config file
            raise _problem(path, key, unknown_key_problem(key, agent_keys, f"{algo} config key"))
    for key, value in nested.items():
        if key not in agent_keys:
            hint = (f" (the file is a {file_algo} run's config; leave out --algo {algo})"
                    if file_algo and file_algo != algo else "")
            raise _problem(path, f"agent_config.{key}", unknown_key_problem(key, agent_keys, f"{algo} config key")
                           + hint)
        out.agent[key] = value
    if "agent_config" in data and not out.run:
        out.run["algo"] = algo  # {"agent_config": {...}} alone is a run config too
    _check_agent_values(path, algo, out)
    _check_env_settings(path, out.run.get("env_settings", {}))
    return out


def _run_value(path: str, key: str, value: Any) -> Any:
    kinds = RUN_KEYS[key]
    kinds = kinds if isinstance(kinds, tuple) else (kinds,)
    ok = any(isinstance(value, k) and not (k is int and isinstance(value, bool)) for k in kinds)
    if not ok:
        from uavsim.scenario.errors import kind, show

        want = " or ".join({str: "a string", int: "an integer", bool: "a boolean", dict: "an object",
                            type(None): "null"}[k] for k in kinds)
        raise _problem(path, key, f"must be {want}, got {kind(value)} {show(value)}")
    if key in LOW and value < LOW[key]:
        raise _problem(path, key, f"must be >= {LOW[key]}, got {value}")
    return value


def _check_agent_values(path: str, algo: str, cfg: ConfigFile) -> None:
    """Each value as the agent config checks it (a "fail" timeout_mode without its penalty is
    completed later, from the map's k_T)."""
    from agents.config import make_config

    probe = dict(cfg.agent)
    if probe.get("timeout_mode") == "fail" and probe.get("timeout_penalty") is None:
        probe["timeout_penalty"] = 0.0
    make_config(algo, probe, where=f"{path}: {'agent_config.' if cfg.is_run else ''}")


def _check_env_settings(path: str, settings: dict[str, Any]) -> None:
    from uavsim.scenario import ScenarioError
    from uavsim.scenario.overrides import apply_overrides

    for key, value in settings.items():
        try:
            apply_overrides({}, {key: value})
        except ScenarioError as exc:
            raise _problem(path, f"env_settings.{key}", exc.problem) from None


def flag_defaults(cfg: ConfigFile | None, **flags: Any) -> dict[str, Any]:
    """Each flag's value: as given, else the file's run key of that name, else None."""
    run = cfg.run if cfg is not None else {}
    return {name: value if value is not None else run.get(name) for name, value in flags.items()}


def training_env(cfg, env_id: str | None, scenario: str | None, settings: dict[str, Any]):
    """The env of a new run: the flags, over a run config's env (its map content and settings)
    unless --env names another env."""
    if cfg is None or not cfg.is_run or (env_id is not None and env_id != cfg.run.get("env_id", DEFAULT_ENV)):
        return envs.choose_env(env_id=env_id, scenario=scenario, settings=settings)
    if (env_id or cfg.run.get("env_id", DEFAULT_ENV)) == DEFAULT_ENV:
        settings = {**cfg.run.get("env_settings", {}), **settings}
    return envs.choose_env(env_id=env_id, scenario=scenario, settings=settings, trained=cfg.trained())


def eval_spec(choice, env, *, every: int | None, episodes: int | None, scenario: str | None, seed: int | None,
              run: dict[str, Any], settings: dict[str, Any] | None = None):
    """The evaluation of a run (None when ``every`` is None or 0); adds ``eval_scenario`` to ``run``.
    Its env: ``choice``, the training env, or the map ``scenario`` with the training's env
    ``settings`` (default ``choice.settings``); ``env`` is the training env, whose spaces it must have."""
    import functools

    from agents.evalcb import EvalSpec

    if not every:
        return None
    eval_choice = choice
    if scenario is not None:
        if not choice.is_pursuit:
            raise ValueError(f"--eval-scenario: only for {DEFAULT_ENV}, not --env {choice.env_id}")
        eval_choice = envs.choose_env(env_id=choice.env_id, scenario=scenario,
                                      settings=choice.settings if settings is None else settings)
    probe = envs.make_env(eval_choice)  # a map that cannot be built, or one of other shapes, fails now
    try:
        for what in ("observation_space", "action_space"):
            got, want = getattr(probe, what).shape, getattr(env, what).shape
            if got != want:
                raise ValueError(f"--eval-scenario {scenario}: its {what.split('_')[0]}s have shape {got}, the "
                                 f"training map's {want} (another lidar.n_rays?); the agent cannot fly it")
    finally:
        probe.close()
    run["eval_scenario"] = scenario
    return EvalSpec(every=every, episodes=episodes or DEFAULT_EVAL_EPISODES, seed=EVAL_SEED if seed is None else seed,
                    make_env=functools.partial(envs.make_env, eval_choice))
