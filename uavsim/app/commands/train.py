"""``uavsim train``: flags -> ``uavsim.app.training.runs`` (a new run, a resumed one, a fine-tuning start)."""
from __future__ import annotations

import argparse
import sys

from uavsim.app.commands import fail
from agents.cpu import DEFAULT_THREADS
from uavsim.app.training.runs import resume_run, train_run
from uavsim.app.envs import kwargs as envkw
from uavsim.app.envs import DEFAULT_ENV
from uavsim.app.training.config import DEFAULT_EVAL_EPISODES, TRAIN_NOTES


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
        return fail(None, str(exc))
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
