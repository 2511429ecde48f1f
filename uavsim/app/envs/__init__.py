"""The ONE place that decides which env a command runs on: train, resume, evaluate, record, demo,
reproduce and diagnose all build their env here, so a scenario field means the same everywhere.

How the env of a command is resolved (docs/MODEL.md, "Runs"):

1. The map: the ``--scenario`` given (several maps: one family, ``uavsim.scenario.loading``); else, for a trained agent, the map content it trained on
   (the scenario dict its run stored; for runs older than that, its scenario name); else
   ``simple``. Every field of the map file is used as written.
2. Settings (``--noise``, ``--max-steps``, ...): a flag overrides the map's field only when it is
   given (``env_settings`` drops the ones left at None). A run older than the stored scenario
   dict is rebuilt as it trained: its recorded noise flag is applied when no map is given.
3. A trained agent flown on a map given (``choose_flight_env``: evaluate, record, watch, demo, the
   editor's flights, ``maps benchmark``) keeps the sensor and the reward it trained with
   (``TRAINED_SECTIONS``): the lidar fields and reward weights of its training map that differ
   from the test map's are applied over it, and so is its memory guide (``guide``) on a map that
   has none, and so are the settings a model's record names under ``flown_with`` (``FLOWN_WITH``:
   a shipped agent flown with the memory guide it did not train with; on its own training map
   too), and one line on stderr names them. An observation
   means what the agent learned only under the lidar it learned with; the reward changes returns,
   never an outcome. Only the command line overrides them (a flag, ``--env-kwargs``): a map file's
   lidar and reward sections describe the map's own default agent, and a bundled map states every
   field, so they cannot tell a deliberate choice from a default. The task (arena, obstacles,
   dynamics, episode rules) stays the test map's.

A run records what it trained on (``run_record``): the map's name or path as given, the
settings given, the full scenario dict and its hash (``uavsim.scenario.scenario_hash``). Testing
an agent warns (``training_mismatch``) when the test lidar differs from the training one, and
when a map of the same name has different content from the one it trained on.
"""
from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import uavsim

DEFAULT_ENV = uavsim.ENV_ID
DEFAULT_SCENARIO = "simple"
SENSOR_FIELDS = ("n_rays", "range", "fov_deg", "detect_walls")
"""Lidar settings an agent's observation depends on (noise is chosen per test, so not listed)."""
PER_TEST_FIELDS = (("lidar", "noise"),)
"""Fields a test chooses for itself: not a difference of map content."""
TRAINED_SECTIONS = ("lidar", "reward")
"""The scenario sections a trained agent is flown with from its own training map (point 3 above)."""


@dataclass(frozen=True)
class EnvChoice:
    """Which env to build: ``gym.make(env_id, scenario=scenario, **settings)``."""

    env_id: str
    scenario: Any
    """A bundled name, a JSON path or a scenario dict; None for an env other than the pursuit env."""
    label: str
    """How the map is named in file names, tables and messages ("simple", a path, the env id)."""
    settings: dict[str, Any] = field(default_factory=dict)
    """Flat overrides (``uavsim.params.OVERRIDES`` names) for this command: those given, plus
    ``applied``."""
    applied: dict[str, Any] = field(default_factory=dict)
    """The trained agent's own sensor and reward settings applied over the map (``choose_flight_env``)."""

    @property
    def is_pursuit(self) -> bool:
        return self.env_id == uavsim.ENV_ID

    @property
    def stem(self) -> str:
        """The label as a file-name part: "simple", "my-map" for "maps/my-map.json"."""
        return Path(self.label).stem if self.is_pursuit else self.env_id.replace("/", "_")


def env_settings(*, noise: bool | None = None, max_steps: int | None = None, **more: Any) -> dict[str, Any]:
    """The settings a command was given: every argument left at None is dropped, so the map's
    own value stands."""
    given = {"noise": noise, "max_steps": max_steps, **more}
    # guide=None is a choice (no memory guide, e.g. --env-kwargs guide=null), not a setting left out
    return {k: v for k, v in given.items() if v is not None or k == "guide"}


def choose_env(*, env_id: str | None = None, scenario: Any = None, settings: dict[str, Any] | None = None,
               trained: dict[str, Any] | None = None) -> EnvChoice:
    """The env for a new run (``trained`` None) or for a trained agent (``trained`` = its run record)."""
    trained = trained or {}
    env_id = env_id or trained.get("env_id") or DEFAULT_ENV
    settings = dict(settings or {})
    if env_id != uavsim.ENV_ID:
        if scenario is not None or settings:
            given = "/".join(["--scenario"] * (scenario is not None) + [f"--{k.replace('_', '-')}" for k in settings])
            raise ValueError(f"{given}: only for {uavsim.ENV_ID}, not --env {env_id}")
        return EnvChoice(env_id, None, env_id)
    if isinstance(scenario, (list, tuple)):  # several maps (--scenario a.json b.json): one family, as a dict
        if len(scenario) == 1:
            scenario = scenario[0]
        else:
            from uavsim.scenario.loading import family_document

            scenario = family_document(scenario)
    if scenario is not None:
        return EnvChoice(env_id, scenario, _label(scenario), settings)
    content = trained.get("scenario_dict")
    if isinstance(content, dict):  # the map content the agent trained on
        return EnvChoice(env_id, content, _label(trained.get("scenario") or content), settings)
    if trained.get("scenario"):  # a run from before the scenario dict was stored: rebuilt as it trained
        settings.setdefault("noise", bool(trained.get("noise")))
        return EnvChoice(env_id, trained["scenario"], _label(trained["scenario"]), settings)
    return EnvChoice(env_id, DEFAULT_SCENARIO, DEFAULT_SCENARIO, settings)


def choose_flight_env(*, env_id: str | None = None, scenario: Any = None, settings: dict[str, Any] | None = None,
                      trained: dict[str, Any] | None = None, name: Any = None, announce: bool = True) -> EnvChoice:
    """``choose_env`` for flying a trained agent (``trained``: its run record): on a map given, its
    training sensor and reward are applied (``trained_settings``) unless ``settings`` (the command
    line) sets them; ``announce``: one line on stderr naming what was applied to ``name``."""
    from dataclasses import replace

    choice = choose_env(env_id=env_id, scenario=scenario, settings=settings, trained=trained)
    if choice.is_pursuit and scenario is None and trained and flown_with(trained):
        applied = {k: v for k, v in flown_with(trained).items() if k not in choice.settings}
        if applied and announce:
            print(f"uavsim: {applied_line(name, applied, tuple(applied))}", file=sys.stderr)
        return replace(choice, settings={**applied, **choice.settings}, applied=applied)
    if not choice.is_pursuit or scenario is None or not trained:
        return choice  # another env, or the map it trained on (its own sensor and reward)
    from uavsim.scenario import load_scenario

    try:
        tested = load_scenario(choice.scenario)
    except (ValueError, OSError):
        return choice  # building the env reports what is wrong with the map
    applied = trained_settings(trained, tested, given=choice.settings)
    if not applied:
        return choice
    choice = replace(choice, settings={**applied, **choice.settings}, applied=applied)
    if announce:
        print(f"uavsim: {applied_line(name, applied, tuple(flown_with(trained)))}", file=sys.stderr)
    return choice


def trained_settings(trained: dict[str, Any], tested: Any = None, *, given: dict[str, Any] | None = None) -> dict[str, Any]:
    """The flat overrides that give ``tested`` (a ``Scenario``; None: the defaults) the lidar and
    reward of the map the run ``trained`` on: each field of ``TRAINED_SECTIONS`` that differs,
    except those ``given`` sets. {} when the training map cannot be read from here."""
    from uavsim import params as P

    source = trained_map(trained)
    if source is None:
        return {}
    tested = P.Scenario() if tested is None else tested
    given = given or {}
    out: dict[str, Any] = {}
    for flat, (section, key) in P.OVERRIDES.items():
        if section in TRAINED_SECTIONS and flat not in given:
            mine = getattr(getattr(source, section), key)
            if mine != getattr(getattr(tested, section), key):
                out[flat] = mine
    # The memory guide is part of the sensor; a map that has a guide section chose it (none is the
    # default), so it stays, e.g. for flying an agent trained without one with it.
    if source.guide is not None and tested.guide is None and "guide" not in given:
        from dataclasses import asdict

        out["guide"] = asdict(source.guide)
    return out


def stated_reward(scenario: Any) -> dict[str, Any]:
    """The reward weights the map's own documents set in their ``reward`` section, as flat names
    (``k_obs``...): what a user wrote for a run to train with, which fine-tuning keeps over the
    source agent's (``trained_settings``'s ``given``). ``scenario`` as ``--scenario`` gives it: a
    bundled name, a path, a dict, or a list of those (a family). {} for anything unreadable here
    (building the env reports what is wrong with it)."""
    from uavsim import params as P
    from uavsim.scenario.reading import read_source

    flat = {key: name for name, (section, key) in P.OVERRIDES.items() if section == "reward"}
    out: dict[str, Any] = {}
    for source in scenario if isinstance(scenario, (list, tuple)) else [scenario]:
        if source is None or hasattr(source, "reward"):  # a built Scenario: every field is filled in
            continue
        try:
            data = read_source(source)[0]
        except (ValueError, OSError):
            continue
        reward = data.get("reward")
        if isinstance(reward, dict):
            out.update({flat[k]: v for k, v in reward.items() if k in flat})
    return out


def trained_map(trained: dict[str, Any]):
    """``trained_scenario`` with the run's recorded noise flag (runs that stored only the map's
    name trained with noise given as a flag); a map a run names relative to the checkout it trained
    in, ``scenarios/NAME.json``, is also read from the bundled maps (installed or not)."""
    from dataclasses import replace

    from uavsim.scenario import SCENARIO_DIR

    sc = trained_scenario(trained)
    where = trained.get("scenario")
    parts = Path(where).parts if isinstance(where, str) else ()
    if sc is None and len(parts) > 1 and parts[0] == "scenarios":
        sc = trained_scenario({"scenario": str(SCENARIO_DIR.joinpath(*parts[1:]))})
    if sc is not None and trained.get("noise") and not sc.lidar.noise:
        sc = replace(sc, lidar=replace(sc.lidar, noise=True))
    guide = flown_with(trained).get("guide")
    if sc is not None and guide is not None:
        from uavsim.scenario import load_scenario

        sc = replace(sc, guide=load_scenario("simple", guide=guide).guide)
    return sc


FLOWN_WITH = ("guide",)
"""Settings a model's record may name under ``flown_with``: part of the agent's sensor although its
training map did not have them (a shipped agent flown with the memory guide). Applied as a
training map's own are."""


def flown_with(trained: dict[str, Any]) -> dict[str, Any]:
    """The record's ``flown_with`` settings (``FLOWN_WITH``); ``ValueError`` for any other key."""
    extra = trained.get("flown_with") or {}
    if not isinstance(extra, dict) or set(extra) - set(FLOWN_WITH):
        raise ValueError(f"the model's record: flown_with may hold {', '.join(FLOWN_WITH)} only, got {extra!r}")
    return extra


def applied_line(name: Any, applied: dict[str, Any], shipped: tuple[str, ...] = ()) -> str:
    """"flying NAME with the settings it trained with: detect_walls=true, k_T=30 (...)"; the keys
    of ``shipped`` (a model's ``flown_with``) are named as what it is shipped with."""
    import json

    def shown(keys):
        return ", ".join(f"{k}={json.dumps(applied[k])}" for k in keys)

    trained = [k for k in applied if k not in shipped]
    extra = [k for k in applied if k in shipped]
    who = f"{name} " if name else ""
    parts = ([f"the settings it trained with: {shown(trained)}"] if trained else []) + \
        ([f"{'and ' if trained else ''}the settings it is shipped with: {shown(extra)}"] if extra else [])
    return f"flying {who}with {' '.join(parts)} (a flag or --env-kwargs KEY=VALUE overrides them)"


def _label(scenario: Any) -> str:
    if isinstance(scenario, dict):
        return str(scenario.get("name") or "scenario")
    if hasattr(scenario, "name") and not isinstance(scenario, (str, Path)):
        return str(scenario.name)
    return str(scenario)


def make_env(choice: EnvChoice, **gym_kwargs: Any):
    """Build the chosen env (``gym_kwargs``: e.g. ``render_mode``, ``render_size``)."""
    import gymnasium as gym

    if choice.is_pursuit:
        return gym.make(choice.env_id, scenario=choice.scenario, **choice.settings, **gym_kwargs,
                        disable_env_checker=True)
    try:
        return gym.make(choice.env_id, **gym_kwargs, disable_env_checker=True)
    except gym.error.Error as exc:
        raise ValueError(f"--env {choice.env_id}: {exc}") from None


def run_record(choice: EnvChoice, env) -> dict[str, Any]:
    """What a run stores about its env (in config.json and every checkpoint's ``run``)."""
    record: dict[str, Any] = {"env_id": choice.env_id, "scenario": None, "noise": False}
    if choice.is_pursuit:
        from uavsim.scenario import scenario_hash, scenario_to_dict

        sc = env.unwrapped.scenario
        record.update(scenario=choice.label, noise=bool(sc.lidar.noise), env_settings=dict(choice.settings),
                      scenario_dict=scenario_to_dict(sc), scenario_hash=scenario_hash(sc))
    return record


def _policy_dims(policy: Any) -> tuple[int | None, int | None]:
    """(observation size, action size) a policy's actor takes and gives (None where unknown)."""
    if getattr(policy, "obs_dim", None) is not None:  # agents.numpy_policy.NumpyPolicy
        return int(policy.obs_dim), int(policy.act_dim)
    actor = getattr(policy, "actor", None)
    layers = [m for m in actor.modules() if hasattr(m, "in_features")] if hasattr(actor, "modules") else []
    if not layers:
        return None, None
    return int(layers[0].in_features), int(layers[-1].out_features)


def check_policy_fits(path: Any, policy: Any, choice: EnvChoice, env, *, env_given: bool = True) -> None:
    """Refuse, with a ``ValueError`` naming ``path``, a policy that cannot fly ``env``: one trained
    on another env id (unless that env was asked for: ``env_given``), or whose observation or
    action size differs from the env's (a lidar with another ray count, say)."""
    trained_env = (getattr(policy, "run", None) or {}).get("env_id")
    if trained_env and trained_env != choice.env_id and not env_given:
        raise ValueError(f"{path}: a policy trained on {trained_env}, not on {choice.env_id}, "
                         f"which this command flies; it cannot be used here")
    obs_dim, act_dim = _policy_dims(policy)
    env_obs = math.prod(env.observation_space.shape) if env.observation_space.shape else None
    env_act = math.prod(env.action_space.shape) if getattr(env.action_space, "shape", None) else None
    if obs_dim is not None and env_obs is not None and obs_dim != env_obs:
        where = f"{choice.env_id} ({choice.label})" if choice.is_pursuit else choice.env_id
        detail = ""
        if trained_env and trained_env != choice.env_id:
            detail = f" (it was trained on {trained_env})"
        elif choice.is_pursuit and obs_dim > env_obs - env.unwrapped.scenario.lidar.n_rays:
            n_rays = env.unwrapped.scenario.lidar.n_rays
            fixed = env_obs - n_rays
            detail = (f": the policy was trained with {obs_dim - fixed} lidar rays, the map has lidar.n_rays "
                      f"{n_rays}; test it on a map with the lidar it trained with")
        raise ValueError(f"{path}: the policy takes observations of {obs_dim} values, {where} gives {env_obs}"
                         + detail)
    if act_dim is not None and env_act is not None and act_dim != env_act:
        raise ValueError(f"{path}: the policy gives actions of {act_dim} values, {choice.env_id} takes {env_act}")


RESULTS_DIR = Path("results")
"""Where result files go unless the user names one (git-ignored; never inside models/ or runs/)."""


def default_result_path(kind: str, checkpoint: Any, label: str, seed: int) -> Path:
    """``results/KIND-RUN-LABEL-sSEED.json``, RUN the checkpoint's folder (e.g. ``mptd3-simple``)."""
    run = Path(checkpoint).resolve().parent.name or "policy"
    return RESULTS_DIR / f"{kind}-{run}-{label}-s{seed}.json"


def scenario_meta(env) -> dict[str, Any]:
    """The tested map's name and hash, for result files."""
    from uavsim.scenario import scenario_hash

    sc = env.unwrapped.scenario
    return {"scenario_name": sc.name, "scenario_hash": scenario_hash(sc)}


# ---------------------------------------------------------------------------- mismatch warnings
def trained_scenario(trained: dict[str, Any]):
    """The ``Scenario`` a run trained on: its stored dict, else its name loaded now (None when
    that cannot be read from here, e.g. a path relative to another directory)."""
    from uavsim.scenario import load_scenario

    source = trained.get("scenario_dict") or trained.get("scenario")
    if source is None:
        return None
    try:
        return load_scenario(source)
    except (ValueError, OSError):
        return None


def sensor_mismatch(trained_on: Any, tested_on: Any) -> str | None:
    """What differs between the lidar a policy was trained with and the one it is tested with.

    ``trained_on`` is a run record (or, as before, the training scenario's name or path, or
    None); ``tested_on`` a loaded ``Scenario``. None when they agree or the training scenario
    cannot be read: a missing check stays silent rather than failing.
    """
    run = trained_on if isinstance(trained_on, dict) else {"scenario": trained_on}
    trained = trained_scenario(run)
    if trained is None:
        return None
    diffs = [f"{f} {getattr(trained.lidar, f)!r} -> {getattr(tested_on.lidar, f)!r}"
             for f in SENSOR_FIELDS if getattr(trained.lidar, f) != getattr(tested_on.lidar, f)]
    if not diffs:
        return None
    return (f"the test map's lidar differs from the one the agent was trained with ({_label(run.get('scenario'))}): "
            + ", ".join(diffs) + "; its observations mean something else here")


def content_mismatch(trained: dict[str, Any], tested_on: Any, settings: dict[str, Any] | None = None) -> str | None:
    """When the test map has the training map's name but other content (say scenarios/simple.json
    was edited after training): which fields differ. The test's own ``settings`` and per-test
    fields (noise) are not differences. None for runs that stored no scenario dict."""
    content = trained.get("scenario_dict")
    if not isinstance(content, dict):
        return None
    from uavsim.scenario import load_scenario, scenario_hash, scenario_to_dict

    if content.get("name") != tested_on.name:
        return None  # another map, tested on purpose (the sensor check covers what matters)
    try:
        reference = load_scenario(content, **(settings or {}))
    except (ValueError, OSError):
        return None
    if scenario_hash(reference) == scenario_hash(tested_on):
        return None
    diffs = _diff(scenario_to_dict(reference), scenario_to_dict(tested_on))
    if not diffs:
        return None
    shown = ", ".join(diffs[:6]) + (f" and {len(diffs) - 6} more" if len(diffs) > 6 else "")
    return (f"the map {tested_on.name!r} is not the one the agent was trained on (its content changed since): "
            f"{shown}")


def _diff(a: dict, b: dict, prefix: str = "") -> list[str]:
    out = []
    for key in sorted(set(a) | set(b)):
        path = f"{prefix}{key}"
        if tuple(path.split(".")) in PER_TEST_FIELDS or key == "description":
            continue
        va, vb = a.get(key), b.get(key)
        if isinstance(va, dict) and isinstance(vb, dict):
            out += _diff(va, vb, path + ".")
        elif isinstance(va, list) or isinstance(vb, list):
            if va != vb:
                out.append(f"{path} changed ({len(va or [])} -> {len(vb or [])} entries)")
        elif va != vb:
            out.append(f"{path} {va!r} -> {vb!r}")
    return out


def training_mismatch(trained: dict[str, Any], choice: EnvChoice, env) -> list[str]:
    """The warnings for testing an agent that trained per ``trained`` on ``env``."""
    if not choice.is_pursuit or not trained:
        return []
    sc = env.unwrapped.scenario
    found = [sensor_mismatch(trained, sc), content_mismatch(trained, sc, choice.settings)]
    return [w for w in found if w]


def warn_training_mismatch(trained: dict[str, Any], choice: EnvChoice, env) -> list[str]:
    """Print ``training_mismatch``'s warnings on stderr; return them."""
    warnings = training_mismatch(trained, choice, env)
    for problem in warnings:
        print(f"uavsim: warning: {problem}", file=sys.stderr)
    return warnings
