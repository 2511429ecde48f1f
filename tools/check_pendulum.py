"""Learning check: our TD3 with its defaults on Gymnasium's Pendulum-v1.

Pass: mean return >= -200 over 10 deterministic episodes after at most 20,000 env steps
(RL Baselines3 Zoo reports -152 +/- 90 for TD3 at 20k steps). Not a unit test: it takes a few
minutes on two CPU cores.

    python tools/check_pendulum.py [--steps 20000] [--algo td3] [--seed 0] [--bf16] [--threads 1]
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time

import gymnasium as gym
import numpy as np
import torch

from agents import load_config, load_policy, train
from agents.registry import agent_class, algorithm_names
from agents.rollout import run_episode

THRESHOLD = -200.0


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=20_000)
    p.add_argument("--algo", choices=algorithm_names(), default="td3")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--bf16", action="store_true", help="bf16 autocast in the update")
    p.add_argument("--set", action="append", default=[], dest="overrides", metavar="KEY=VALUE")
    p.add_argument("--eval-episodes", type=int, default=10)
    args = p.parse_args(argv)
    torch.set_num_threads(args.threads)
    config = load_config(args.algo, None, args.overrides + (["bf16=true"] if args.bf16 else []))
    env = gym.make("Pendulum-v1")
    agent = agent_class(args.algo)(env.observation_space, env.action_space, config, seed=args.seed)
    with tempfile.TemporaryDirectory() as out:
        t0 = time.perf_counter()
        result = train(env, agent, out, episodes=10**9, seed=args.seed, max_total_steps=args.steps,
                       checkpoint_every=0, show_progress=sys.stderr.isatty(), tensorboard=False, save_replay=False)
        elapsed = time.perf_counter() - t0
        policy = load_policy(f"{out}/checkpoint.pt")
    eval_env = gym.make("Pendulum-v1")
    returns = [run_episode(eval_env, policy, seed=10_000 + args.seed * 100 + i).episode_return
               for i in range(args.eval_episodes)]
    mean, std = float(np.mean(returns)), float(np.std(returns))
    ok = mean >= THRESHOLD
    print(f"{args.algo} on Pendulum-v1, seed {args.seed}, {result.total_steps} steps "
          f"({result.total_steps / elapsed:.0f} steps/s, {elapsed:.0f} s, threads {args.threads}, bf16 {config.bf16}, "
          f"learning_starts {config.learning_starts}): mean return over {len(returns)} deterministic episodes "
          f"{mean:.1f} +/- {std:.1f} -> {'PASS' if ok else 'FAIL'} (threshold {THRESHOLD:.0f}; RL Zoo -152 +/- 90)")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
