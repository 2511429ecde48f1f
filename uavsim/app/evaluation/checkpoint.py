"""Evaluating a policy file, a shipped model or a scripted policy on its env, and writing the result JSON."""
from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any, NamedTuple

from agents.cpu import set_threads
from agents.fileio import atomic_write_json
from uavsim.app.envs import kwargs as envkw
from uavsim.app import envs
from uavsim.app.evaluation.results import SEEDING, check_overwrite, numpy_actor, result_settings, settings_name


def _evaluate(policy, choice, env, episodes: int, seed: int, workers: int, progress: bool, meta: dict,
              sequential: bool):
    """The batched evaluation on envs of ``choice``, or with ``sequential`` its one-env reference on ``env``."""
    import functools

    from uavsim.app.evaluation.batched import evaluate_batched, evaluate_sequential

    if sequential:
        return evaluate_sequential(policy, env, episodes, seed, progress=progress,
                                   meta={"seeding": SEEDING, **meta, "evaluator": "sequential"})
    if workers < 0:
        raise ValueError(f"--workers: must be >= 0, got {workers}")
    return evaluate_batched(policy, functools.partial(envs.make_env, choice), episodes, seed, workers=workers,
                            progress=progress, meta={"seeding": SEEDING, **meta, "evaluator": "batched"})


class Evaluated(NamedTuple):
    result: Any
    """The ``EvaluationResult``."""
    out: Path
    """Where its JSON was written."""
    algo: str
    label: str
    """The test map (and "-noise"), or the env id for another env."""


def evaluate_checkpoint(checkpoint: str | os.PathLike, *, scenario: str | None = None, episodes: int = 1000,
                        noise: bool | None = None, seed: int = 12345, out: str | os.PathLike | None = None,
                        env_id: str | None = None, threads: int | None = None, progress: bool = False,
                        extra_meta: dict[str, Any] | None = None, workers: int = 0,
                        sequential: bool = False, env_kwargs: dict[str, Any] | None = None,
                        overwrite: bool = True) -> Evaluated:
    """Evaluate the deterministic policy of ``checkpoint`` and write the result JSON.

    The env is resolved by ``uavsim.app.envs.choose_env``: ``scenario`` defaults to the map the
    run trained on, ``noise`` overrides the map's own setting only when given; ``out`` defaults to
    ``results/eval-RUN-LABEL-sSEED-nEPISODES-HASH.json`` (RUN: the checkpoint's folder name, HASH:
    ``evaluation.settings_digest`` of the test settings, so other settings get another file);
    ``extra_meta`` is added to the result's meta. With ``overwrite`` false, a result file that
    holds a result of other settings or another checkpoint is refused (``ValueError``) before
    any episode runs (``evaluation.check_overwrite``); the command passes false unless
    ``--overwrite``.
    Episode i is reset with ``seed + i`` (``evaluation.SEEDING``); the episodes run batched
    (``uavsim.app.evaluation.batched``, ``workers`` processes, 0 = one per CPU), or one after another
    with ``sequential``, the reference path: the same numbers (the policy runs as a numpy actor
    in both, whose batched rows equal its single calls).
    """
    if episodes < 1:
        raise ValueError(f"--episodes: must be >= 1, got {episodes}")
    set_threads(threads)
    from uavsim.app.zoo import catalog

    given = checkpoint
    checkpoint = catalog.resolve(checkpoint)  # a shipped model's name -> its actor file
    policy = catalog.load_policy(checkpoint)  # agents.load_policy, or a Stable-Baselines3 zip
    run = policy.run or {}
    # on a map given: the sensor and reward it trained with, unless the command line sets them
    choice = envs.choose_flight_env(env_id=env_id, scenario=scenario, settings=envkw.merge(env_kwargs, noise=noise),
                                    trained=run, name=given)
    env = envs.make_env(choice)
    try:
        envs.check_policy_fits(checkpoint, policy, choice, env, env_given=env_id is not None)
        catalog.check_spaces(checkpoint, policy, env)
        meta = {"checkpoint": str(checkpoint), "algo": policy.algo, "env_id": choice.env_id,
                "scenario": choice.label if choice.is_pursuit else None}
        if choice.is_pursuit:
            envs.warn_training_mismatch(run, choice, env)
            meta.update(noise=bool(env.unwrapped.scenario.lidar.noise), **envs.scenario_meta(env),
                        env_settings=dict(choice.settings), trained_settings_applied=dict(choice.applied),
                        trained_scenario_hash=run.get("scenario_hash"))
        else:
            meta["noise"] = False
        label = f"{choice.stem}{'-noise' if meta['noise'] else ''}" if choice.is_pursuit else choice.stem
        settings = result_settings({"episodes": episodes, "seed": seed, "meta": meta})
        out = Path(out) if out else settings_name(envs.default_result_path("eval", checkpoint, label, seed), settings)
        if not overwrite:
            check_overwrite(out, settings, checkpoint)
        result = _evaluate(numpy_actor(policy), choice, env, episodes, seed, workers, progress, meta, sequential)
    finally:
        env.close()
    result.meta.update(extra_meta or {})
    atomic_write_json(out, result.to_dict())
    return Evaluated(result, out, policy.algo, label)


def evaluate_scripted(policy: str, *, scenario: str | None = None, episodes: int = 1000, noise: bool | None = None,
                      seed: int = 12345, out: str | os.PathLike | None = None, env_id: str | None = None,
                      progress: bool = False, workers: int = 0, sequential: bool = False,
                      env_kwargs: dict[str, Any] | None = None, overwrite: bool = True) -> Evaluated:
    """``evaluate_checkpoint`` for a policy without a checkpoint: ``"pursuit"`` (the scripted
    chaser, ``uavsim.policies.pursuit_policy``; batched, or one episode after another with
    ``sequential``) or ``"planner"`` (``uavsim.planner.PlannerPolicy``, which knows the map:
    always one episode after another, ``uavsim.app.evaluation.planner``). The same protocol (episode
    i reset with ``seed + i``), result JSON and default name (``results/eval-POLICY-MAP-sSEED-...``);
    ``meta["policy"]`` names it and ``meta["checkpoint"]`` is None. The map defaults to simple."""
    from agents.rollout import batch_policy
    from uavsim.app.evaluation.planner import PLANNER, evaluate_planner
    from uavsim.app.envs import RESULTS_DIR
    from uavsim.policies import pursuit_policy

    if policy not in ("pursuit", PLANNER):
        raise ValueError(f"--policy: must be pursuit or planner, got {policy!r}")
    if episodes < 1:
        raise ValueError(f"--episodes: must be >= 1, got {episodes}")
    if env_id is not None and env_id != envs.DEFAULT_ENV:
        raise ValueError(f"--env {env_id}: --policy {policy} flies only {envs.DEFAULT_ENV}")
    choice = envs.choose_env(env_id=env_id, scenario=scenario, settings=envkw.merge(env_kwargs, noise=noise))
    env = envs.make_env(choice)
    try:
        meta = {"checkpoint": None, "policy": policy, "algo": policy, "env_id": choice.env_id,
                "scenario": choice.label, "noise": bool(env.unwrapped.scenario.lidar.noise),
                **envs.scenario_meta(env), "env_settings": dict(choice.settings)}
        label = f"{choice.stem}{'-noise' if meta['noise'] else ''}"
        settings = result_settings({"episodes": episodes, "seed": seed, "meta": meta})
        out = Path(out) if out else settings_name(RESULTS_DIR / f"eval-{policy}-{label}-s{seed}.json", settings)
        if not overwrite:
            check_overwrite(out, settings)
            _check_same_policy(out, policy)
        if policy == PLANNER:
            result = evaluate_planner(env, episodes, seed, progress=progress,
                                      meta={"seeding": SEEDING, **meta, "evaluator": "sequential"})
        else:
            result = _evaluate(batch_policy(pursuit_policy(env.unwrapped.scenario)), choice, env, episodes, seed,
                               workers, progress, meta, sequential)
    finally:
        env.close()
    atomic_write_json(out, result.to_dict())
    return Evaluated(result, out, policy, label)


def _check_same_policy(out: Path, policy: str) -> None:
    """``ValueError`` when ``out`` holds the result of another policy or of a checkpoint (the
    settings check compares the test settings only)."""

    if not out.exists():
        return
    try:
        meta = json.loads(out.read_text(encoding="utf-8")).get("meta") or {}
    except (OSError, ValueError, AttributeError):
        meta = {}
    theirs = meta.get("policy") or meta.get("checkpoint")
    if theirs != policy:
        raise ValueError(f"{out}: holds a result of {theirs!r}, not --policy {policy}; give another --out, "
                         "or --overwrite to replace it")
