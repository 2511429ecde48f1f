"""Training speed: our TD3 vs Stable-Baselines3's TD3, same hyperparameters, networks and env.

Both: Pendulum-v1 (or --env), actor and critics 400-300 ReLU, B = 256, Adam 3e-4, gamma 0.99,
tau 0.005, policy delay 2, target noise 0.2 clipped 0.5, exploration N(0, 0.1), train_freq 1,
gradient_steps 1, the same learning_starts. A wrapper around the env stamps the time at step
``learning_starts`` and at the last step, so steps/s is measured over the training phase
(env step + action + one gradient update), the warm-up and setup excluded. Variants alternate
and repeat (``--repeats``); the median is reported, since the machine may be shared.

    python tools/bench_train.py [--steps 3000] [--learning-starts 1000] [--threads 1 2] [--repeats 2]
                                [--variants ours ours-bf16 sb3]
"""
from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import tempfile
import time

import gymnasium as gym
import numpy as np
import torch


class StepClock(gym.Wrapper):
    """Stamps perf_counter at step ``start`` and at every step after it."""

    def __init__(self, env: gym.Env, start: int) -> None:
        super().__init__(env)
        self.start, self.steps, self.t_start, self.t_last = start, 0, None, None

    def step(self, action):
        out = self.env.step(action)
        self.steps += 1
        now = time.perf_counter()
        if self.steps == self.start:
            self.t_start = now
        self.t_last = now
        return out

    def rate(self) -> float:
        return (self.steps - self.start) / (self.t_last - self.t_start)


def run_ours(env_id: str, steps: int, learning_starts: int, bf16: bool, seed: int) -> float:
    from agents import TD3, make_config, train

    env = StepClock(gym.make(env_id), learning_starts)
    agent = TD3(env.observation_space, env.action_space,
                make_config("td3", {"learning_starts": learning_starts, "bf16": bf16}), seed=seed)
    with tempfile.TemporaryDirectory() as out:
        train(env, agent, out, episodes=10**9, seed=seed, max_total_steps=steps, checkpoint_every=0,
              show_progress=False, tensorboard=False, save_replay=False)
    return env.rate()


def run_sb3(env_id: str, steps: int, learning_starts: int, seed: int) -> float:
    from stable_baselines3 import TD3 as SB3TD3
    from stable_baselines3.common.noise import NormalActionNoise

    env = StepClock(gym.make(env_id), learning_starts)
    n = env.action_space.shape[0]
    model = SB3TD3("MlpPolicy", env, learning_rate=3e-4, buffer_size=1_000_000, learning_starts=learning_starts,
                   batch_size=256, tau=0.005, gamma=0.99, train_freq=1, gradient_steps=1,
                   action_noise=NormalActionNoise(np.zeros(n), 0.1 * np.ones(n)), policy_delay=2,
                   target_policy_noise=0.2, target_noise_clip=0.5, policy_kwargs={"net_arch": [400, 300]},
                   device="cpu", seed=seed, verbose=0)
    model.learn(total_timesteps=steps)
    return env.rate()


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--env", default="Pendulum-v1")
    p.add_argument("--steps", type=int, default=3000)
    p.add_argument("--learning-starts", type=int, default=1000)
    p.add_argument("--threads", type=int, nargs="+", default=[1])
    p.add_argument("--repeats", type=int, default=2)
    p.add_argument("--variants", nargs="+", default=["ours", "ours-bf16", "sb3"],
                   choices=["ours", "ours-bf16", "sb3"])
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)
    if args.env.startswith("uavsim/"):
        import uavsim  # noqa: F401  (registers the pursuit env)
    if args.steps <= args.learning_starts + 10:
        p.error("--steps must exceed --learning-starts")

    results: dict[tuple[int, str], list[float]] = {}
    for threads in args.threads:
        torch.set_num_threads(threads)
        for rep in range(args.repeats):
            for variant in args.variants:
                if variant == "sb3":
                    rate = run_sb3(args.env, args.steps, args.learning_starts, args.seed)
                else:
                    rate = run_ours(args.env, args.steps, args.learning_starts, variant == "ours-bf16", args.seed)
                results.setdefault((threads, variant), []).append(rate)
                print(f"  threads {threads} {variant:<10} repeat {rep + 1}: {rate:7.1f} steps/s", file=sys.stderr)

    load = " ".join(f"{x:.1f}" for x in os.getloadavg())
    print(f"\n{args.env}, {args.steps - args.learning_starts} training steps after {args.learning_starts} warm-up, "
          f"B=256, 400-300, torch {torch.__version__}, median of {args.repeats}; {os.cpu_count()} CPUs "
          f"({platform.processor() or platform.machine()}), load average {load}")
    print(f"{'threads':>7}  {'variant':<10} {'steps/s':>8}  {'vs sb3':>7}")
    for threads in args.threads:
        base = statistics.median(results[(threads, "sb3")]) if (threads, "sb3") in results else None
        for variant in args.variants:
            rate = statistics.median(results[(threads, variant)])
            ratio = f"{rate / base:6.2f}x" if base else "      -"
            print(f"{threads:>7}  {variant:<10} {rate:8.1f}  {ratio}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
