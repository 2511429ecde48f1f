"""``uavsim train`` and ``uavsim evaluate``: tie the agents (agents/) to the envs.

torch and the agents are imported inside the command functions, so ``uavsim --help`` stays fast.
"""
from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import Any

DEFAULT_ENV = "uavsim/Pursuit-v0"
DEFAULT_THREADS = 1
"""One torch thread: on the shared 2-core box a second thread made updates several times slower
(docs/BENCHMARK_TRAIN.md); pass --threads 2 on an idle machine."""


def register(groups) -> None:
    p = groups.add_parser(
        "train", help="train TD3 or MPTD3 (on the pursuit env, or any Gymnasium Box env with --env)",
        description="Train an agent; writes runs/NAME/{config.json,metrics.csv,checkpoint.pt,replay.npz,tb/}. "
                    "Ctrl-C saves a checkpoint; --resume continues it.")
    p.add_argument("--algo", choices=("td3", "mptd3"), default=None, help="algorithm (default mptd3)")
    p.add_argument("--scenario", default=None, help="scenario name or JSON path for the pursuit env (default simple)")
    p.add_argument("--noise", action="store_true", default=None, help="lidar noise on (Sec. 5.2)")
    p.add_argument("--episodes", type=int, default=None, help="episodes in total, resumed ones included (default 2000)")
    p.add_argument("--seed", type=int, default=None, help="seed of the env and the agent (default 0)")
    p.add_argument("--out", default=None, help="run directory (default runs/ALGO-SCENARIO-sSEED)")
    p.add_argument("--config", default=None, metavar="FILE.json", help="agent config JSON (keys of TD3Config/MPTD3Config)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", dest="overrides",
                   help="override one agent config key (value read as JSON), e.g. --set batch_size=128; repeatable")
    p.add_argument("--checkpoint-every", type=int, default=None, metavar="K", help="checkpoint every K episodes (default 50)")
    p.add_argument("--threads", type=int, default=None, metavar="N", help=f"torch threads (default {DEFAULT_THREADS})")
    p.add_argument("--resume", default=None, metavar="RUN_DIR", help="continue the run in RUN_DIR")
    p.add_argument("--env", default=None, metavar="ID", help=f"Gymnasium env id (default {DEFAULT_ENV})")
    p.add_argument("--max-steps", type=int, default=None, metavar="N", help="also stop after N env steps in total")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--no-tensorboard", action="store_true", help="no TensorBoard event files")
    p.set_defaults(func=cmd_train)

    e = groups.add_parser(
        "evaluate", help="evaluate a checkpoint's deterministic policy",
        description="Run the deterministic policy of CHECKPOINT (training checkpoint or exported actor) for N "
                    "episodes; prints success/collision/out-of-bounds/timeout rates, mean steps and path length "
                    "and writes them as JSON.")
    e.add_argument("checkpoint", metavar="CHECKPOINT", help="checkpoint.pt of a run, or an exported actor file")
    e.add_argument("--scenario", default=None, help="scenario to evaluate on (default: the training scenario)")
    e.add_argument("--episodes", type=int, default=1000, help="test episodes (default 1000, as the paper)")
    e.add_argument("--noise", action=argparse.BooleanOptionalAction, default=None,
                   help="lidar noise on (--noise) or off (--no-noise); default: as the run was trained")
    e.add_argument("--seed", type=int, default=12345, help="seed of the first test episode (default 12345)")
    e.add_argument("--out", default=None, metavar="FILE.json", help="result JSON (default beside the checkpoint)")
    e.add_argument("--env", default=None, metavar="ID", help="Gymnasium env id (default: the training env)")
    e.add_argument("--threads", type=int, default=None, metavar="N", help=f"torch threads (default {DEFAULT_THREADS})")
    e.add_argument("--progress", action="store_true", help="show a progress bar")
    e.set_defaults(func=cmd_evaluate)


def _fail(message: str) -> int:
    print(f"uavsim: error: {message}", file=sys.stderr)
    return 2


def _set_threads(threads: int | None) -> None:
    import torch

    if threads is not None and threads < 1:
        raise ValueError(f"--threads: must be >= 1, got {threads}")
    torch.set_num_threads(threads or DEFAULT_THREADS)


def make_env(env_id: str, scenario: str | None, noise: bool | None) -> Any:
    """The pursuit env with its scenario and noise, or any registered Gymnasium env."""
    import gymnasium as gym

    import uavsim

    if env_id == uavsim.ENV_ID:
        try:
            import uavsim.env  # noqa: F401  (a clear error while the env is missing)
        except ImportError as exc:
            raise ValueError(f"--env {env_id}: the pursuit env is not available ({exc})") from None
        return gym.make(env_id, scenario=scenario or "simple", noise=bool(noise), disable_env_checker=True)
    if scenario is not None or noise:
        raise ValueError(f"--scenario/--noise: only for {uavsim.ENV_ID}, not --env {env_id}")
    try:
        return gym.make(env_id, disable_env_checker=True)
    except gym.error.Error as exc:
        raise ValueError(f"--env {env_id}: {exc}") from None


def cmd_train(args: argparse.Namespace) -> int:
    try:
        return _train(args)
    except ValueError as exc:  # CheckpointError, ScenarioError and config errors included
        return _fail(str(exc))


def _train(args: argparse.Namespace) -> int:
    for flag, value, low in (("--episodes", args.episodes, 1), ("--checkpoint-every", args.checkpoint_every, 0),
                             ("--max-steps", args.max_steps, 1)):
        if value is not None and value < low:
            raise ValueError(f"{flag}: must be >= {low}, got {value}")
    _set_threads(args.threads)
    import agents

    if args.resume is not None:
        for flag, value in (("--algo", args.algo), ("--scenario", args.scenario), ("--noise", args.noise),
                            ("--seed", args.seed), ("--config", args.config), ("--env", args.env),
                            ("--out", args.out)):
            if value is not None:
                raise ValueError(f"{flag}: cannot be changed when resuming (--resume {args.resume} keeps its own)")
        if args.overrides:
            raise ValueError(f"--set: cannot change the agent config when resuming (--resume {args.resume})")
        agent, data = agents.resume_run(args.resume)
        run = dict(data.get("run", {}))
        env = make_env(run.get("env_id", DEFAULT_ENV), run.get("scenario"), run.get("noise"))
        episodes = args.episodes or int(run.get("episodes", 2000))
        checkpoint_every = args.checkpoint_every if args.checkpoint_every is not None else int(run.get("checkpoint_every", 50))
        out, seed = Path(args.resume), int(run.get("seed", 0))
        done = int(data["progress"]["episode"])
        print(f"resuming {out} at episode {done}, {data['progress']['total_steps']} steps", file=sys.stderr)
    else:
        import uavsim

        algo = args.algo or "mptd3"
        env_id = args.env or DEFAULT_ENV
        is_pursuit = env_id == uavsim.ENV_ID
        scenario = (args.scenario or "simple") if is_pursuit else args.scenario
        config = agents.load_config(algo, args.config, args.overrides)
        env = make_env(env_id, scenario, args.noise)
        seed = 0 if args.seed is None else args.seed
        episodes = args.episodes or 2000
        checkpoint_every = 50 if args.checkpoint_every is None else args.checkpoint_every
        name = Path(scenario).stem if is_pursuit else env_id.replace("/", "_")
        out = Path(args.out or f"runs/{algo}-{name}{'-noise' if args.noise else ''}-s{seed}")
        if (out / "checkpoint.pt").exists() or (out / "metrics.csv").exists():
            raise ValueError(f"--out {out}: already holds a run; use --resume {out} or another --out")
        agent = agents.agent_class(algo)(env.observation_space, env.action_space, config, seed=seed)
        run = {"algo": algo, "scenario": scenario if is_pursuit else None, "noise": bool(args.noise), "env_id": env_id}
        data = None

    result = agents.train(env, agent, out, episodes=episodes, seed=seed, run=run, checkpoint_every=checkpoint_every,
                          resume_data=data, show_progress=not args.no_progress,
                          tensorboard=not args.no_tensorboard, max_total_steps=args.max_steps)
    env.close()
    state = "interrupted" if result.interrupted else "done"
    print(f"{state}: {result.episodes} episodes, {result.total_steps} steps, success rate (last 100) "
          f"{result.success_rate:.2%}; checkpoint {out / 'checkpoint.pt'}", file=sys.stderr)
    if result.interrupted:
        print(f"resume with: uavsim train --resume {out}", file=sys.stderr)
        return 130
    return 0


def cmd_evaluate(args: argparse.Namespace) -> int:
    try:
        return _evaluate(args)
    except ValueError as exc:
        return _fail(str(exc))


def _evaluate(args: argparse.Namespace) -> int:
    if args.episodes < 1:
        raise ValueError(f"--episodes: must be >= 1, got {args.episodes}")
    _set_threads(args.threads)
    import agents
    from uavsim.evaluation import evaluate_policy, format_table, warn_sensor_mismatch, write_json

    if not os.path.exists(args.checkpoint):
        raise ValueError(f"CHECKPOINT {args.checkpoint}: no such file")
    policy = agents.load_policy(args.checkpoint)
    run = policy.run or {}
    env_id = args.env or run.get("env_id") or DEFAULT_ENV
    import uavsim

    is_pursuit = env_id == uavsim.ENV_ID
    scenario = (args.scenario or run.get("scenario") or "simple") if is_pursuit else args.scenario
    noise = args.noise if args.noise is not None else (bool(run.get("noise")) if is_pursuit else None)
    env = make_env(env_id, scenario, noise)
    if is_pursuit:
        warn_sensor_mismatch(run.get("scenario"), env.unwrapped.scenario)
    meta = {"checkpoint": str(args.checkpoint), "algo": policy.algo, "env_id": env_id, "scenario": scenario,
            "noise": bool(noise)}
    result = evaluate_policy(policy, env, episodes=args.episodes, seed=args.seed, progress=args.progress, meta=meta)
    env.close()
    label = f"{Path(scenario).stem}{'-noise' if noise else ''}" if is_pursuit else env_id.replace("/", "_")
    out = Path(args.out) if args.out else Path(args.checkpoint).parent / f"eval-{label}-s{args.seed}.json"
    write_json(out, result.to_dict())
    print(f"{policy.algo} on {label}, {args.episodes} episodes, deterministic policy")
    print(format_table(result))
    print(f"written {out}", file=sys.stderr)
    return 0
