"""``uavsim train`` and ``uavsim evaluate``: tie the agents (agents/) to the envs.

``train_run``, ``resume_run`` and ``evaluate_checkpoint`` are the library functions behind the
commands (``demo`` and ``tools/reproduce.py`` call them); ``cmd_*`` only map flags to them.
torch and the agents are imported inside the functions, so ``uavsim --help`` stays fast.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path
from typing import Any, NamedTuple

from agents.fileio import atomic_write_json
from uavsim.app import env_kwargs as envkw
from uavsim.app import runs
from uavsim.app import train_config
from uavsim.app.evaluation import (SEEDING, check_overwrite, evaluate_policy, format_rates, format_table,
                                   numpy_actor, result_settings, settings_name)
from uavsim.app.runs import DEFAULT_ENV
from uavsim.app.train_config import DEFAULT_EVAL_EPISODES, TRAIN_NOTES

DEFAULT_THREADS = 1
"""One torch thread: on the shared 2-core box a second thread made updates several times slower
(docs/BENCHMARK_TRAIN.md); pass --threads 2 on an idle machine."""


def register(groups) -> None:
    p = groups.add_parser(
        "train", help="train TD3 or MPTD3 (on the pursuit env, or any Gymnasium Box env with --env)",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description="Train an agent; writes runs/NAME/{config.json,metrics.csv,checkpoint.pt,replay.npz,tb/}. "
                    "Ctrl-C saves a checkpoint; --resume continues it.\n\n" + TRAIN_NOTES)
    from agents.registry import algorithm_names  # torch-free: the names only

    p.add_argument("--algo", choices=algorithm_names(), default=None, help="algorithm (default mptd3)")
    p.add_argument("--scenario", nargs="+", default=None, metavar="MAP",
                   help="scenario name or JSON path for the pursuit env (default simple); several maps "
                   "(--scenario maps/*.json) train on a family, one map drawn per episode, seeded")
    p.add_argument("--noise", action=argparse.BooleanOptionalAction, default=None,
                   help="lidar noise on (--noise) or off (--no-noise); default: as the scenario file says")
    p.add_argument("--episodes", type=int, default=None, help="episodes in total, resumed ones included (default 2000)")
    p.add_argument("--seed", type=int, default=None, help="seed of the env and the agent (default 0)")
    p.add_argument("--out", default=None, help="run directory (default runs/ALGO-SCENARIO-sSEED)")
    p.add_argument("--config", default=None, metavar="FILE.json",
                   help="agent config JSON (keys of TD3Config/MPTD3Config), or a run's own config.json: its "
                        "agent config, and its algo, map, env settings, seed, episodes and evaluation as "
                        "defaults that the flags given here override")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", dest="overrides",
                   help="override one agent config key (value read as JSON), e.g. --set batch_size=128; repeatable")
    p.add_argument("--checkpoint-every", type=int, default=None, metavar="K", help="checkpoint every K episodes (default 50)")
    p.add_argument("--threads", type=int, default=None, metavar="N", help=f"torch threads (default {DEFAULT_THREADS})")
    p.add_argument("--resume", default=None, metavar="RUN_DIR", help="continue the run in RUN_DIR")
    p.add_argument("--init-from", default=None, metavar="MODEL_OR_RUN",
                   help="start a new run from a trained agent's actor and critics (a run folder, its checkpoint.pt, "
                        "or a model that ships networks.pt, e.g. mptd3-kT30-walls-simple) to fine-tune it on "
                        "--scenario; its algorithm, agent config and training lidar and reward are the defaults "
                        "(flags override them); replay, optimizers and RNGs start fresh")
    p.add_argument("--env", default=None, metavar="ID", help=f"Gymnasium env id (default {DEFAULT_ENV})")
    p.add_argument("--max-steps", type=int, default=None, metavar="N", help="also stop after N env steps in total")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--no-tensorboard", action="store_true", help="no TensorBoard event files")
    p.add_argument("--eval-every", type=int, default=None, metavar="N",
                   help="every N training episodes, test the deterministic policy (default 0: never; as SB3's "
                        "EvalCallback, only when asked for); writes RUN/evaluations.csv and RUN/best.pt")
    p.add_argument("--eval-episodes", type=int, default=None, metavar="K",
                   help=f"test episodes per evaluation (default {DEFAULT_EVAL_EPISODES})")
    p.add_argument("--eval-scenario", default=None, metavar="MAP",
                   help="map of the test episodes, with the training's env settings (default: the training map)")
    p.add_argument("--eval-seed", type=int, default=None, metavar="S",
                   help="test episode i is reset with seed S + i, the same in every evaluation "
                        "(default 1000000: apart from uavsim evaluate's 12345 + i)")
    envkw.add_argument(p)
    p.set_defaults(func=cmd_train)

    e = groups.add_parser(
        "evaluate", help="evaluate a checkpoint's deterministic policy (or the scripted pursuit, or the planner)",
        description="Run the deterministic policy of CHECKPOINT (training checkpoint or exported actor), or "
                    "--policy pursuit|planner, for N episodes; prints the capture rate (episodes that end "
                    "captured), the tracking rate (1 - collision - out of bounds: episodes without a failure), the "
                    "collision/out-of-bounds/timeout rates, mean steps and path length, and writes them as JSON "
                    "(docs/MODEL.md defines both rates).")
    e.add_argument("checkpoint", nargs="?", metavar="CHECKPOINT",
                   help="checkpoint.pt of a run, an exported actor file, a shipped model's name (uavsim models), "
                        "or a Stable-Baselines3 model zip (TD3, SAC, PPO)")
    e.add_argument("--policy", choices=("pursuit", "planner"), default=None,
                   help="evaluate without a checkpoint: the scripted pursuit, or the planner that knows the whole "
                        "map (uavsim.planner: the upper bound; flown one episode after another); the map "
                        "defaults to simple")
    e.add_argument("--scenario", default=None, help="scenario to evaluate on (default: the map the run trained on)")
    e.add_argument("--episodes", type=int, default=1000, help="test episodes (default 1000, as the paper)")
    e.add_argument("--noise", action=argparse.BooleanOptionalAction, default=None,
                   help="lidar noise on (--noise) or off (--no-noise); default: as the scenario says (with no "
                        "--scenario: the map the run trained on, noise as trained)")
    e.add_argument("--seed", type=int, default=12345, help="seed of the first test episode (default 12345)")
    e.add_argument("--out", default=None, metavar="FILE.json",
                   help="result JSON (default results/eval-RUN-MAP-sSEED-nEPISODES-HASH.json, RUN = the "
                        "checkpoint's folder, HASH = 8 hex digits of the test settings: map content, noise, "
                        "env kwargs, episodes, seed)")
    e.add_argument("--overwrite", action="store_true",
                   help="replace the result file even when it holds a result of other settings or another "
                        "checkpoint (without it that is refused)")
    e.add_argument("--env", default=None, metavar="ID", help="Gymnasium env id (default: the training env)")
    e.add_argument("--threads", type=int, default=None, metavar="N", help=f"torch threads (default {DEFAULT_THREADS})")
    e.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                   help="a progress bar on stderr (default: when stderr is a terminal)")
    e.add_argument("--workers", type=int, default=0, metavar="N",
                   help="processes stepping the batched evaluation (default 0: one per CPU)")
    e.add_argument("--sequential", action="store_true",
                   help="one episode after another (the reference path; the same numbers)")
    envkw.add_argument(e)
    e.set_defaults(func=cmd_evaluate)


def _fail(message: str) -> int:
    print(f"uavsim: error: {message}", file=sys.stderr)
    return 2


def _set_threads(threads: int | None) -> None:
    import torch

    if threads is not None and threads < 1:
        raise ValueError(f"--threads: must be >= 1, got {threads}")
    torch.set_num_threads(threads or DEFAULT_THREADS)


def cmd_train(args: argparse.Namespace) -> int:
    try:
        _check_train_flags(args)
        if args.resume is not None:
            result, out = resume_run(args.resume, episodes=args.episodes, checkpoint_every=args.checkpoint_every,
                                     max_steps=args.max_steps, progress=not args.no_progress,
                                     tensorboard=not args.no_tensorboard, threads=args.threads)
        else:
            result, out = train_run(algo=args.algo, scenario=args.scenario, noise=args.noise,
                                    env_kwargs=envkw.parse(args.env_kwargs), episodes=args.episodes,
                                    seed=args.seed, out=args.out, config=args.config, overrides=args.overrides,
                                    checkpoint_every=args.checkpoint_every, env_id=args.env,
                                    max_steps=args.max_steps, progress=not args.no_progress,
                                    tensorboard=not args.no_tensorboard, threads=args.threads,
                                    eval_every=args.eval_every, eval_episodes=args.eval_episodes,
                                    eval_scenario=args.eval_scenario, eval_seed=args.eval_seed,
                                    init_from=args.init_from)
    except (ValueError, FileNotFoundError) as exc:  # CheckpointError, ScenarioError and config errors included
        return _fail(str(exc))
    state = "interrupted" if result.interrupted else "done"
    print(f"{state}: {result.episodes} episodes, {result.total_steps} steps, success rate (last 100) "
          f"{result.success_rate:.2%}; checkpoint {out / 'checkpoint.pt'}", file=sys.stderr)
    if result.interrupted:
        print(f"resume with: uavsim train --resume {out}", file=sys.stderr)
        return 128 + int(getattr(result, "signal", None) or 2)  # 130 after Ctrl-C, 143 after SIGTERM
    return 0


def _check_train_flags(args: argparse.Namespace) -> None:
    for flag, value, low in (("--episodes", args.episodes, 1), ("--checkpoint-every", args.checkpoint_every, 0),
                             ("--max-steps", args.max_steps, 1), ("--eval-every", args.eval_every, 0),
                             ("--eval-episodes", args.eval_episodes, 1)):
        if value is not None and value < low:
            raise ValueError(f"{flag}: must be >= {low}, got {value}")
    if args.resume is None:
        return
    for flag, value in (("--algo", args.algo), ("--scenario", args.scenario), ("--noise", args.noise),
                        ("--seed", args.seed), ("--config", args.config), ("--env", args.env),
                        ("--out", args.out), ("--eval-every", args.eval_every),
                        ("--eval-episodes", args.eval_episodes), ("--eval-scenario", args.eval_scenario),
                        ("--eval-seed", args.eval_seed), ("--init-from", args.init_from)):
        if value is not None:
            raise ValueError(f"{flag}: cannot be changed when resuming (--resume {args.resume} keeps its own)")
    if args.overrides:
        raise ValueError(f"--set: cannot change the agent config when resuming (--resume {args.resume})")
    if args.env_kwargs:
        raise ValueError(f"--env-kwargs: cannot change the env when resuming (--resume {args.resume} keeps its own)")


def train_run(*, algo: str | None = None, scenario: str | None = None, noise: bool | None = None,
              episodes: int | None = None, seed: int | None = None, out: str | os.PathLike | None = None,
              config: str | None = None, overrides: list[str] = (), checkpoint_every: int | None = None,
              env_id: str | None = None, max_steps: int | None = None, progress: bool = True,
              tensorboard: bool = True, threads: int | None = None, env_kwargs: dict[str, Any] | None = None,
              eval_every: int | None = None, eval_episodes: int | None = None, eval_scenario: str | None = None,
              eval_seed: int | None = None, init_from: str | os.PathLike | None = None):
    """Train a new run; ``(agents.TrainResult, run_dir)``. None means the command's default;
    ``noise`` (or any setting) overrides the scenario file only when given; ``env_kwargs``: more
    settings (``uavsim.params.OVERRIDES`` names, as ``--env-kwargs`` gives them). ``config``: an
    agent config JSON or a run's config.json, whose run keys are the defaults of the arguments
    left at None (``uavsim.app.train_config``). ``eval_every``: evaluate every so many episodes
    (None or 0: never) ``eval_episodes`` test episodes on ``eval_scenario`` (default the training
    map), test episode i seeded ``eval_seed + i``. ``init_from``: start from that agent's networks
    (``agents.warmstart``; its algo, agent config and trained lidar and reward as defaults)."""
    _set_threads(threads)
    from agents import registry

    source = _warm_source(init_from) if init_from is not None else None
    if source is not None:
        if algo is not None and algo != source["algo"]:
            raise ValueError(f"--init-from {init_from}: was trained by {source['algo']}, not {algo}: drop --algo "
                             f"or use --algo {source['algo']}")
        algo = source["algo"]
        if config is None:  # the source's agent config (its networks' sizes), then --set
            overrides = [*source["config_items"], *overrides]
    cfg = train_config.read_config_file(config, algo) if config is not None else None
    d = train_config.flag_defaults(cfg, algo=algo, seed=seed, episodes=episodes, checkpoint_every=checkpoint_every,
                                   eval_every=eval_every, eval_episodes=eval_episodes, eval_seed=eval_seed,
                                   eval_scenario=eval_scenario)
    unused = [f for f, v in (("--eval-episodes", eval_episodes), ("--eval-scenario", eval_scenario),
                             ("--eval-seed", eval_seed)) if v is not None]
    if unused and not d["eval_every"]:
        raise ValueError(f"{'/'.join(unused)}: evaluation is off; turn it on with --eval-every N")
    algo = d["algo"] or "mptd3"
    settings = envkw.merge(env_kwargs, noise=noise)
    choice = train_config.training_env(cfg, env_id, scenario, settings)
    env = runs.make_env(choice)
    if source is not None and hasattr(env.unwrapped, "scenario"):
        applied = runs.trained_settings(source["run"], env.unwrapped.scenario, given=settings)
        if applied:  # the source's sensor and reward on the new map: what its networks were trained for
            env.close()
            choice = train_config.training_env(cfg, env_id, scenario, {**settings, **applied})
            env = runs.make_env(choice)
            shown = ", ".join(f"{k}={json.dumps(v)}" for k, v in applied.items())
            print(f"fine-tuning {init_from} with the settings it trained with: {shown} "
                  "(a flag or --env-kwargs KEY=VALUE overrides them)", file=sys.stderr)
    try:
        agent_config = _agent_config(algo, cfg, list(overrides), env)
        run = {"algo": algo, **runs.run_record(choice, env)}
        seed = 0 if d["seed"] is None else d["seed"]
        out = Path(out or f"runs/{algo}-{choice.stem}{'-noise' if run['noise'] else ''}-s{seed}")
        if (out / "checkpoint.pt").exists() or (out / "metrics.csv").exists():
            raise ValueError(f"--out {out}: already holds a run; use --resume {out} or another --out")
        evaluation = train_config.eval_spec(choice, env, every=d["eval_every"], episodes=d["eval_episodes"],
                                            scenario=d["eval_scenario"], seed=d["eval_seed"], run=run)
        agent = registry.agent_class(algo)(env.observation_space, env.action_space, agent_config, seed=seed)
        if source is not None:
            from agents.warmstart import init_from as warm_start

            started = warm_start(agent, source["path"])
            run["init_from"] = {**started, "init_from": str(init_from)}  # as given: a name or a relative path
    except BaseException:
        env.close()
        raise
    return _train(env, agent, out, run=run, resume_data=None, episodes=d["episodes"] or 2000, seed=seed,
                  checkpoint_every=50 if d["checkpoint_every"] is None else d["checkpoint_every"], max_steps=max_steps,
                  progress=progress, tensorboard=tensorboard, evaluation=evaluation)


def _warm_source(init_from: str | os.PathLike) -> dict[str, Any]:
    """What ``--init-from`` starts from: its file, algo, agent config (as --set items) and run record."""
    from agents.warmstart import find_source, source_networks

    path = find_source(init_from)
    data = source_networks(path)
    items = [f"{k}={json.dumps(v)}" for k, v in data["config"].items()]
    return {"path": path, "algo": data["algo"], "config_items": items, "run": data.get("run") or {}}


def _agent_config(algo: str, cfg, overrides: list[str], env):
    """The agent config: the defaults, then ``cfg``'s values (a ``train_config.ConfigFile``),
    then ``--set``. In timeout_mode "fail" a timeout costs what a failure costs (Eq. 10): without
    a timeout_penalty of its own, it is the map's k_T."""
    import agents

    _check_config_keys(algo, overrides)
    scenario = getattr(env.unwrapped, "scenario", None)
    penalty = None if scenario is None else float(scenario.reward.k_T)
    items = [*(cfg.override_items() if cfg is not None else ()), *overrides]
    return agents.load_config(algo, None, items, timeout_penalty=penalty)


def _check_config_keys(algo: str, overrides: list[str]) -> None:
    """``--set KEY=...`` with an unknown KEY: "did you mean" (as the map files' messages say it)."""
    import dataclasses

    from agents import registry
    from uavsim.scenario.errors import unknown_key_problem

    known = sorted(f.name for f in dataclasses.fields(registry.config_class(algo)))
    for item in overrides:
        key = item.split("=", 1)[0].strip()
        if key and "=" in item and key not in known:
            raise ValueError(f"--set {key}: " + unknown_key_problem(key, known, f"{algo} config key"))


def resume_run(run_dir: str | os.PathLike, *, episodes: int | None = None, checkpoint_every: int | None = None,
               max_steps: int | None = None, progress: bool = True, tensorboard: bool = True,
               threads: int | None = None):
    """Continue the run in ``run_dir`` (to ``episodes`` in total, default its own budget)."""
    _set_threads(threads)
    import agents

    agent, data = agents.resume_run(run_dir)
    run = dict(data.get("run", {}))
    env = runs.make_env(runs.choose_env(trained=run))  # the map content (or, for old runs, name + noise) it trained on
    out = Path(run_dir)
    print(f"resuming {out} at episode {data['progress']['episode']}, {data['progress']['total_steps']} steps",
          file=sys.stderr)
    every = checkpoint_every if checkpoint_every is not None else int(run.get("checkpoint_every", 50))
    try:  # the evaluation it was started with, if any
        evaluation = train_config.eval_spec(runs.choose_env(trained=run), env, every=run.get("eval_every"),
                                            episodes=run.get("eval_episodes"), scenario=run.get("eval_scenario"),
                                            seed=run.get("eval_seed"), run=run, settings=run.get("env_settings", {}))
    except BaseException:
        env.close()
        raise
    return _train(env, agent, out, run=run, resume_data=data, episodes=episodes or int(run.get("episodes", 2000)),
                  seed=int(run.get("seed", 0)), checkpoint_every=every, max_steps=max_steps, progress=progress,
                  tensorboard=tensorboard, evaluation=evaluation)


def _train(env, agent, out: Path, *, run, resume_data, episodes, seed, checkpoint_every, max_steps, progress,
           tensorboard, evaluation=None):
    import agents

    try:
        result = agents.train(env, agent, out, episodes=episodes, seed=seed, run=run,
                              checkpoint_every=checkpoint_every, resume_data=resume_data, show_progress=progress,
                              tensorboard=tensorboard, max_total_steps=max_steps, evaluation=evaluation)
    finally:
        env.close()
    return result, out


def _evaluate_batched(policy, choice, episodes: int, seed: int, workers: int, progress: bool, meta: dict):
    import functools

    from uavsim.app.batch_eval import evaluate_batched

    if workers < 0:
        raise ValueError(f"--workers: must be >= 0, got {workers}")
    return evaluate_batched(policy, functools.partial(runs.make_env, choice), episodes, seed, workers=workers,
                            progress=progress, meta={"seeding": SEEDING, **meta, "evaluator": "batched"})


def cmd_evaluate(args: argparse.Namespace) -> int:
    if args.checkpoint is not None and args.policy is not None:
        return _fail(f"evaluate: give a CHECKPOINT or --policy, not both (CHECKPOINT {args.checkpoint} and "
                     f"--policy {args.policy} given)")
    if args.checkpoint is None and args.policy is None:
        return _fail("evaluate: give a CHECKPOINT (a policy file or a shipped model's name: uavsim models) "
                     "or --policy pursuit|planner")
    try:
        if args.policy is not None:
            ev = evaluate_scripted(args.policy, scenario=args.scenario, episodes=args.episodes, noise=args.noise,
                                   env_kwargs=envkw.parse(args.env_kwargs), seed=args.seed, out=args.out,
                                   env_id=args.env, progress=sys.stderr.isatty() if args.progress is None
                                   else args.progress, workers=args.workers, sequential=args.sequential,
                                   overwrite=args.overwrite)
        else:
            ev = evaluate_checkpoint(args.checkpoint, scenario=args.scenario, episodes=args.episodes,
                                     noise=args.noise, env_kwargs=envkw.parse(args.env_kwargs),
                                     seed=args.seed, out=args.out, env_id=args.env, threads=args.threads,
                                     progress=sys.stderr.isatty() if args.progress is None else args.progress,
                                     workers=args.workers, sequential=args.sequential, overwrite=args.overwrite)
    except ValueError as exc:
        return _fail(str(exc))
    print(f"{ev.algo} on {ev.label}, {args.episodes} episodes, deterministic policy: "
          f"{format_rates(ev.result.capture_rate, ev.result.tracking_rate)}")
    print(format_table(ev.result))
    print(f"written {ev.out}", file=sys.stderr)
    return 0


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

    The env is resolved by ``uavsim.app.runs.choose_env``: ``scenario`` defaults to the map the
    run trained on, ``noise`` overrides the map's own setting only when given; ``out`` defaults to
    ``results/eval-RUN-LABEL-sSEED-nEPISODES-HASH.json`` (RUN: the checkpoint's folder name, HASH:
    ``evaluation.settings_digest`` of the test settings, so other settings get another file);
    ``extra_meta`` is added to the result's meta. With ``overwrite`` false, a result file that
    holds a result of other settings or another checkpoint is refused (``ValueError``) before
    any episode runs (``evaluation.check_overwrite``); the command passes false unless
    ``--overwrite``.
    Episode i is reset with ``seed + i`` (``evaluation.SEEDING``); the episodes run batched
    (``uavsim.app.batch_eval``, ``workers`` processes, 0 = one per CPU), or one after another
    with ``sequential``, the reference path: the same numbers (the policy runs as a numpy actor
    in both, whose batched rows equal its single calls).
    """
    if episodes < 1:
        raise ValueError(f"--episodes: must be >= 1, got {episodes}")
    _set_threads(threads)
    from uavsim.app import models

    given = checkpoint
    checkpoint = models.resolve(checkpoint)  # a shipped model's name -> its actor file
    policy = models.load_policy(checkpoint)  # agents.load_policy, or a Stable-Baselines3 zip
    run = policy.run or {}
    # on a map given: the sensor and reward it trained with, unless the command line sets them
    choice = runs.choose_flight_env(env_id=env_id, scenario=scenario, settings=envkw.merge(env_kwargs, noise=noise),
                                    trained=run, name=given)
    env = runs.make_env(choice)
    try:
        runs.check_policy_fits(checkpoint, policy, choice, env, env_given=env_id is not None)
        models.check_spaces(checkpoint, policy, env)
        meta = {"checkpoint": str(checkpoint), "algo": policy.algo, "env_id": choice.env_id,
                "scenario": choice.label if choice.is_pursuit else None}
        if choice.is_pursuit:
            runs.warn_training_mismatch(run, choice, env)
            meta.update(noise=bool(env.unwrapped.scenario.lidar.noise), **runs.scenario_meta(env),
                        env_settings=dict(choice.settings), trained_settings_applied=dict(choice.applied),
                        trained_scenario_hash=run.get("scenario_hash"))
        else:
            meta["noise"] = False
        label = f"{choice.stem}{'-noise' if meta['noise'] else ''}" if choice.is_pursuit else choice.stem
        settings = result_settings({"episodes": episodes, "seed": seed, "meta": meta})
        out = Path(out) if out else settings_name(runs.default_result_path("eval", checkpoint, label, seed), settings)
        if not overwrite:
            check_overwrite(out, settings, checkpoint)
        actor = numpy_actor(policy)
        if sequential:
            result = evaluate_policy(actor, env, episodes=episodes, seed=seed, progress=progress,
                                     meta={**meta, "evaluator": "sequential"})
        else:
            result = _evaluate_batched(actor, choice, episodes, seed, workers, progress, meta)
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
    always one episode after another, ``uavsim.app.planner_flight``). The same protocol (episode
    i reset with ``seed + i``), result JSON and default name (``results/eval-POLICY-MAP-sSEED-...``);
    ``meta["policy"]`` names it and ``meta["checkpoint"]`` is None. The map defaults to simple."""
    import numpy as np

    from uavsim.app.planner_flight import PLANNER, evaluate_planner
    from uavsim.app.runs import RESULTS_DIR
    from uavsim.policies import pursuit_policy

    if policy not in ("pursuit", PLANNER):
        raise ValueError(f"--policy: must be pursuit or planner, got {policy!r}")
    if episodes < 1:
        raise ValueError(f"--episodes: must be >= 1, got {episodes}")
    if env_id is not None and env_id != runs.DEFAULT_ENV:
        raise ValueError(f"--env {env_id}: --policy {policy} flies only {runs.DEFAULT_ENV}")
    choice = runs.choose_env(env_id=env_id, scenario=scenario, settings=envkw.merge(env_kwargs, noise=noise))
    env = runs.make_env(choice)
    try:
        meta = {"checkpoint": None, "policy": policy, "algo": policy, "env_id": choice.env_id,
                "scenario": choice.label, "noise": bool(env.unwrapped.scenario.lidar.noise),
                **runs.scenario_meta(env), "env_settings": dict(choice.settings)}
        label = f"{choice.stem}{'-noise' if meta['noise'] else ''}"
        settings = result_settings({"episodes": episodes, "seed": seed, "meta": meta})
        out = Path(out) if out else settings_name(RESULTS_DIR / f"eval-{policy}-{label}-s{seed}.json", settings)
        if not overwrite:
            check_overwrite(out, settings)
            _check_same_policy(out, policy)
        if policy == PLANNER:
            result = evaluate_planner(env, episodes, seed, progress=progress,
                                      meta={"seeding": SEEDING, **meta, "evaluator": "sequential"})
        elif sequential:
            act = pursuit_policy(env.unwrapped.scenario)
            result = evaluate_policy(act, env, episodes=episodes, seed=seed, progress=progress,
                                     meta={**meta, "evaluator": "sequential"})
        else:
            single = pursuit_policy(env.unwrapped.scenario)
            result = _evaluate_batched(lambda obs: np.stack([single(o) for o in obs]), choice, episodes, seed,
                                       workers, progress, meta)
    finally:
        env.close()
    atomic_write_json(out, result.to_dict())
    return Evaluated(result, out, policy, label)


def _check_same_policy(out: Path, policy: str) -> None:
    """``ValueError`` when ``out`` holds the result of another policy or of a checkpoint (the
    settings check compares the test settings only)."""
    import json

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
