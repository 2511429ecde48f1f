"""Training runs: a new one (``train_run``, also from ``--init-from``) and a resumed one (``resume_run``).

The env comes from ``uavsim.app.envs``, the agent from ``agents.registry``; the loop is ``agents.train``.
torch and the agents are imported inside the functions.
"""
from __future__ import annotations

import json
import os
import sys
from pathlib import Path
from typing import Any

from agents.cpu import set_threads
from uavsim.app.envs import kwargs as envkw
from uavsim.app import envs
from uavsim.app.training import config as train_config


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
    left at None (``uavsim.app.training.config``). ``eval_every``: evaluate every so many episodes
    (None or 0: never) ``eval_episodes`` test episodes on ``eval_scenario`` (default the training
    map), test episode i seeded ``eval_seed + i``. ``init_from``: start from that agent's networks
    (``agents.warmstart``; its algo, agent config and trained lidar and reward as defaults)."""
    set_threads(threads)
    from agents import registry

    source = _warm_source(init_from) if init_from is not None else None
    if source is not None:
        if algo is not None and algo != source["algo"]:
            raise ValueError(f"--init-from {init_from}: was trained by {source['algo']}, not {algo}: drop --algo "
                             f"or use --algo {source['algo']}")
        algo = source["algo"]
        if config is None:  # the source's agent config (its networks' sizes), the fine-tuning defaults, then --set
            overrides = [*source["config_items"], *_finetune_items(overrides), *overrides]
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
    env = envs.make_env(choice)
    if source is not None and hasattr(env.unwrapped, "scenario"):
        # the source's sensor and reward on the new map: what its networks were trained for; but a
        # reward weight the map's own file states is the objective its author chose, and stays
        stated = {k: v for k, v in envs.stated_reward(scenario).items() if k not in settings}
        trained = envs.trained_settings(source["run"], env.unwrapped.scenario, given=settings)
        applied = {k: v for k, v in trained.items() if k not in stated}
        kept = {k: v for k, v in trained.items() if k in stated}
        if kept:
            print(f"fine-tuning {init_from} with the map's own reward: "
                  f"{', '.join(f'{k}={json.dumps(stated[k])}' for k in kept)} (its reward section sets them; "
                  f"the agent trained with {', '.join(f'{k}={json.dumps(v)}' for k, v in kept.items())}: "
                  "--env-kwargs KEY=VALUE to train with those)", file=sys.stderr)
        if applied:
            env.close()
            choice = train_config.training_env(cfg, env_id, scenario, {**settings, **applied})
            env = envs.make_env(choice)
            line = envs.applied_line(init_from, applied, tuple(envs.flown_with(source["run"])))
            print(line.replace("flying ", "fine-tuning ", 1), file=sys.stderr)
    try:
        agent_config = _agent_config(algo, cfg, list(overrides), env)
        run = {"algo": algo, **envs.run_record(choice, env)}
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


def _finetune_items(overrides: list[str]) -> list[str]:
    """``agents.warmstart.FINETUNE_DEFAULTS`` that ``--set`` leaves alone, as --set items; says so."""
    from agents.warmstart import FINETUNE_DEFAULTS

    given = {item.split("=", 1)[0].strip() for item in overrides}
    items = [f"{k}={json.dumps(v)}" for k, v in FINETUNE_DEFAULTS.items() if k not in given]
    if items:
        print(f"fine-tuning settings: {' '.join(items)} (the warm-up flies the agent, then TD3+BC keeps it near "
              "its own flights; --set KEY=VALUE overrides them)", file=sys.stderr)
    return items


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
    set_threads(threads)
    import agents

    agent, data = agents.resume_run(run_dir)
    run = dict(data.get("run", {}))
    env = envs.make_env(envs.choose_env(trained=run))  # the map content (or, for old runs, name + noise) it trained on
    out = Path(run_dir)
    print(f"resuming {out} at episode {data['progress']['episode']}, {data['progress']['total_steps']} steps",
          file=sys.stderr)
    every = checkpoint_every if checkpoint_every is not None else int(run.get("checkpoint_every", 50))
    try:  # the evaluation it was started with, if any
        evaluation = train_config.eval_spec(envs.choose_env(trained=run), env, every=run.get("eval_every"),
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
