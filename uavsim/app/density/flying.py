"""Flying the density suite: each model with the lidar it trained with, every layout, batched;
then per density level the mean over layouts of each layout's rates with a 95 % t-interval.

Which settings a model flies with (``resolve_flyer``): the lidar section (ray count, range, field
of view, ``detect_walls``, noise and its sigma) and the reward section of the map it trained on
(its run record), written as the flat overrides ``gym.make`` takes: ``uavsim.app.envs.trained_settings``,
the one rule every command that flies a model follows. The
task itself (arena, obstacles, dynamics, episode rules: capture radius, step limit, spawns) is
the suite's, the same for every model; ``--env-kwargs`` changes it for all. The reward does not
change an outcome, only the return. The scripted ``pursuit`` policy flies the suite's defaults,
and so does ``planner`` (``uavsim.planner``: the pursuer that knows the map, flown one episode
after another by ``uavsim.app.evaluation.planner.run_planner`` with the same episode seeds): where it
fails, the map is the cause; where it catches and an agent does not, the agent is.

Intervals are over layouts, the map-to-map variation the benchmark measures (each layout's rate
also carries its episodes' binomial noise): mean +- t(0.975, L - 1) s / sqrt(L) of the L layout
rates, clipped to [0, 1]; a single layout gives no interval (lo = hi = the rate).
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from uavsim import params as P
from uavsim.app.evaluation.results import tracking_rate
from uavsim.params import OUTCOMES

RATES = ("success", "tracking", "collision", "out_of_bounds", "timeout")
"""The rates plotted, in panel order: success is the capture rate (episodes that end captured),
tracking the tracking rate (1 - collision - out of bounds: episodes that end without a failure)."""
EPISODE_SEED = 12345
"""Episode i of layout slot j is reset with EPISODE_SEED + j * SLOT_STRIDE + i."""
SLOT_STRIDE = 100_000
SCRIPTED = "pursuit"
PLANNER = "planner"

_T975 = (12.706205, 4.302653, 3.182446, 2.776445, 2.570582, 2.446912, 2.364624, 2.306004, 2.262157, 2.228139,
         2.200985, 2.178813, 2.160369, 2.144787, 2.131450, 2.119905, 2.109816, 2.100922, 2.093024, 2.085963,
         2.079614, 2.073873, 2.068658, 2.063899, 2.059539, 2.055529, 2.051831, 2.048407, 2.045230, 2.042272)
"""t(0.975, df) for df = 1..30 (Student's t quantiles, 6 decimals)."""


def t975(df: int) -> float:
    """The 0.975 quantile of Student's t with ``df`` degrees of freedom (table to 30, then the
    Cornish-Fisher expansion in 1/df, within 1e-5 above 30)."""
    if df < 1:
        raise ValueError(f"degrees of freedom must be >= 1, got {df}")
    if df <= len(_T975):
        return _T975[df - 1]
    z = 1.959963984540054
    return (z + (z ** 3 + z) / (4 * df) + (5 * z ** 5 + 16 * z ** 3 + 3 * z) / (96 * df ** 2)
            + (3 * z ** 7 + 19 * z ** 5 + 17 * z ** 3 - 15 * z) / (384 * df ** 3))


def t_interval(values: Sequence[float]) -> tuple[float, float, float]:
    """(mean, lo, hi): the mean of ``values`` with its 95 % t-interval, clipped to [0, 1]."""
    x = np.asarray(values, dtype=float)
    if x.size == 0:
        raise ValueError("no values")
    mean = float(x.mean())
    if x.size == 1:
        return mean, mean, mean
    half = t975(x.size - 1) * float(x.std(ddof=1)) / math.sqrt(x.size)
    return mean, max(0.0, mean - half), min(1.0, mean + half)


# ---------------------------------------------------------------------------- who flies
@dataclass
class Flyer:
    """A model (or the scripted policy) and the settings it is flown with."""

    label: str
    """How tables and the plot name it: the shipped name or "pursuit" as given; for a policy file,
    its folder's name (a run's ``runs/NAME/checkpoint.pt`` -> NAME)."""
    source: str
    """Its policy file ("scripted" for pursuit)."""
    settings: dict[str, Any]
    """Flat overrides (``uavsim.params.OVERRIDES`` names) over the suite's maps."""
    trained_on: str
    make_policy: Callable[[Any], Callable[[np.ndarray], np.ndarray]]
    """scenario -> batch policy (N, obs) -> (N, 2)."""
    run: dict[str, Any] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    """What differs between its training map and the suite's task (flown as the suite's)."""
    policy: Any = None
    """The loaded policy (None for the scripted one): checked against the env's sizes."""
    knows_map: bool = False
    """The planner: flown one episode after another with the env's state (``make_policy`` unused)."""

    def describe(self) -> dict[str, Any]:
        return {"label": self.label, "source": self.source, "trained_on": self.trained_on,
                "flown_with": dict(self.settings), "notes": list(self.notes)}


def _section_overrides(section: str, trained: Any) -> dict[str, Any]:
    """The flat overrides that turn the default ``section`` into ``trained``'s."""
    default = getattr(P.Scenario(), section)
    mine = getattr(trained, section)
    return {flat: getattr(mine, key) for flat, (sec, key) in P.OVERRIDES.items()
            if sec == section and getattr(mine, key) != getattr(default, key)}


def _trained_scenario(run: dict[str, Any], label: str):
    """The map a run trained on (``envs.trained_map``: a relative path also from the checkout)."""
    from uavsim.app import envs

    sc = envs.trained_map(run)
    name = run.get("scenario")
    if sc is None and (run.get("scenario_dict") or name):
        raise ValueError(f"{label}: cannot read the map it trained on ({name!r}), so its lidar settings are "
                         "unknown; run from the directory it was trained in")
    return sc


def resolve_flyer(label: str) -> Flyer:
    """``pursuit``, ``planner`` or a shipped model's name / a policy file -> ``Flyer`` (``ValueError``
    naming it)."""
    if label == PLANNER:
        return Flyer(label, "planner", {}, "(plans on the whole map, no training)", lambda sc: None, knows_map=True)
    if label == SCRIPTED:
        from uavsim.policies import pursuit_policy

        return Flyer(label, "scripted", {}, "(scripted, no training)", lambda sc: _rows(pursuit_policy(sc)))
    from uavsim.app.zoo import catalog
    from uavsim.app.evaluation.results import numpy_actor

    try:
        path = catalog.resolve(label)
        policy = catalog.load_policy(path)
    except (ValueError, OSError) as exc:
        msg = str(exc)
        raise ValueError(msg if label in msg else f"{label}: {msg}") from None
    run = dict(policy.run or {})
    trained = _trained_scenario(run, label)
    settings: dict[str, Any] = {}
    notes = []
    if trained is not None:
        from uavsim.app import envs

        settings.update(envs.trained_settings(run))  # the suite's maps have the default lidar and reward
        for section in ("pursuer", "evader", "episode"):
            if (diff := _section_overrides(section, trained)):
                notes.append(f"trained with {section} " + ", ".join(f"{k}={v!r}" for k, v in diff.items())
                             + "; flown with the suite's")
    actor = numpy_actor(policy)
    shown = label if catalog.looks_like_name(label) else (Path(label).parent.name or Path(label).stem)
    return Flyer(shown, _portable(path), settings, str(run.get("scenario") or "unknown"), lambda sc: actor, run, notes,
                 policy)


def _portable(path) -> str:
    """A policy file as results should record it: relative to the working directory, or to the
    folder that holds the shipped models' folder (the checkout, or the installed package: a shipped
    model reads ``models/NAME/actor.pt`` either way), so a committed benchmark names no machine's paths."""
    from uavsim.app.zoo.catalog import SHIPPED_MODELS

    path = Path(path).resolve()
    for base in (Path.cwd().resolve(), SHIPPED_MODELS.parent.resolve()):
        if path.is_relative_to(base):
            return path.relative_to(base).as_posix()
    return str(path)


def portable_argument(value):
    """A command-line path as a result file records it: a relative one as given, an absolute one
    relative to the working directory or the checkout, or else by its file name alone (a scratch
    file elsewhere on one machine), so a committed result names no machine's folders."""
    if not isinstance(value, str) or not Path(value).is_absolute():
        return value
    shown = _portable(value)
    return Path(shown).name if Path(shown).is_absolute() else shown


def _rows(single: Callable[[np.ndarray], np.ndarray]) -> Callable[[np.ndarray], np.ndarray]:
    """A one-observation policy as a batch policy."""
    return lambda obs: np.stack([single(o) for o in obs])


# ---------------------------------------------------------------------------- flying
def episode_seeds(slot: int, episodes: int, first: int = EPISODE_SEED) -> range:
    start = first + slot * SLOT_STRIDE
    return range(start, start + episodes)


def evaluate_suite(suite, flyers: Sequence[Flyer], episodes: int, *, episode_seed: int = EPISODE_SEED,
                   env_kwargs: dict[str, Any] | None = None, n_envs: int = 16, workers: int = 1,
                   progress: bool = False) -> list[dict[str, Any]]:
    """Every flyer on every layout of ``suite`` (``density.Suite``), ``episodes`` each -> one dict
    per (flyer, layout): its outcome counts and rates, mean steps, and the failed episodes' seeds."""
    from tqdm import tqdm

    from uavsim.app import envs
    from uavsim.app.evaluation.batched import evaluate_seeds
    from uavsim.app.density.suite import layout_doc

    if not 1 <= episodes <= SLOT_STRIDE:
        raise ValueError(f"--episodes: must be between 1 and {SLOT_STRIDE}, got {episodes}")
    layouts = suite.layouts()
    out: list[dict[str, Any]] = []
    with tqdm(total=len(flyers) * len(layouts), unit="map", desc="maps benchmark", disable=not progress,
              dynamic_ncols=True) as bar:
        for flyer in flyers:
            settings = {**flyer.settings, **(env_kwargs or {})}
            for k, layout in enumerate(layouts):
                bar.set_postfix_str(f"{flyer.label} {layout.count} circles")
                doc = layout_doc(layout.obstacles, suite.spec, layout.count, layout.seed)
                choice = envs.EnvChoice(envs.DEFAULT_ENV, doc, doc["name"], settings)
                env = envs.make_env(choice)
                try:
                    if k == 0:
                        _check_first(flyer, choice, env)
                    policy = flyer.make_policy(env.unwrapped.scenario)
                    seeds = episode_seeds(layout.slot, episodes, episode_seed)
                    if flyer.knows_map:  # sequential: it needs the env's state, not a batch of observations
                        from uavsim.app.evaluation.planner import run_planner

                        records = run_planner(env, seeds)
                finally:
                    env.close()
                if not flyer.knows_map:
                    records = evaluate_seeds(policy, functools.partial(envs.make_env, choice), seeds,
                                             n_envs=min(n_envs, episodes), workers=workers)
                out.append(_layout_result(flyer.label, suite, layout, records))
                bar.update(1)
    return out


def _check_first(flyer: Flyer, choice, env) -> None:
    """Refuse a policy that cannot fly the suite; note any lidar mismatch left (there should be none)."""
    from uavsim.app import envs

    if flyer.policy is None:
        return
    envs.check_policy_fits(flyer.source, flyer.policy, choice, env, env_given=False)
    for warning in envs.training_mismatch(flyer.run, choice, env):
        if warning not in flyer.notes:
            flyer.notes.append(warning)


def _layout_result(label: str, suite, layout, records) -> dict[str, Any]:
    n = len(records)
    counts = {o: 0 for o in OUTCOMES}
    for r in records:
        counts[r.outcome] = counts.get(r.outcome, 0) + 1
    level = next(i for i, lv in enumerate(suite.levels) if lv[0].count == layout.count)
    return {
        "model": label, "level": level, "count": layout.count, "slot": layout.slot, "layout_seed": layout.seed,
        "map": layout.name, "density": layout.density, "episodes": n,
        "first_episode_seed": records[0].seed if records else None,
        "outcomes": counts,
        "success": sum(r.success for r in records) / n,
        "tracking": tracking_rate(counts, n),
        "collision": counts["collision"] / n, "out_of_bounds": counts["out_of_bounds"] / n,
        "timeout": counts["timeout"] / n,
        "mean_steps": sum(r.steps for r in records) / n,
        "failures": [{"seed": r.seed, "outcome": r.outcome, "steps": r.steps} for r in records if not r.success],
    }


# ---------------------------------------------------------------------------- aggregation
def layout_rate(result: dict[str, Any], rate: str) -> float:
    """One layout's ``rate``; the tracking rate of a result written before it was recorded comes
    from its outcome counts."""
    if rate == "tracking" and rate not in result:
        if isinstance(result.get("outcomes"), dict):
            return tracking_rate(result["outcomes"], int(result["episodes"]))
        return 1.0 - float(result["collision"]) - float(result["out_of_bounds"])
    return float(result[rate])


def aggregate(results: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per (model, level), in the order first seen: the level's mean density and, for each rate,
    the mean over its layouts with the 95 % t-interval (``t_interval``)."""
    groups: dict[tuple[str, int], list[dict[str, Any]]] = {}
    for r in results:
        groups.setdefault((r["model"], r["level"]), []).append(r)
    rows = []
    for (model, level), rs in groups.items():
        row: dict[str, Any] = {"model": model, "level": level, "count": rs[0]["count"], "layouts": len(rs),
                               "episodes": sum(r["episodes"] for r in rs),
                               "density": float(np.mean([r["density"] for r in rs]))}
        for rate in RATES:
            mean, lo, hi = t_interval([layout_rate(r, rate) for r in rs])
            row[rate] = {"mean": mean, "lo": lo, "hi": hi}
        rows.append(row)
    return rows
