"""Training speed: our TD3 vs Stable-Baselines3's TD3, and both against the machine's matmul roofline.

Both agents: the same env (``--env``, default uavsim/Pursuit-v0), actor and critics 400-300 ReLU,
B = 256, Adam 3e-4, gamma 0.99, tau 0.005, policy delay 2, target noise 0.2 clipped 0.5,
exploration N(0, 0.1), train_freq 1, gradient_steps 1, the same learning_starts, one torch thread
unless ``--threads``. A wrapper around the env stamps the time at step ``learning_starts`` and at
the last step, so steps/s is measured over the training phase (env step + action + store + one
gradient update), the warm-up, setup and the first SKIP_UPDATES updates excluded. Both wall-clock
and CPU-time (``time.process_time``) rates are reported; the CPU-time one does not count the time
other processes held the core, so it is the figure to compare on a shared machine.

The roofline: every matmul one training step performs (each Linear's forward, and the backward
matmuls autograd needs: weight gradients, and input gradients where something upstream needs
them) is listed with its shape at B = 256 (``step_matmuls``); each distinct shape is timed alone
on this machine, in this run, with the faster of torch.mm and numpy.matmul, contiguous operands,
best of several rounds (``gemm_seconds``). Their sum is the time a step could take if it did
nothing but its matmuls at the machine's own rate for those shapes; achieved / roofline =
that time x measured steps/s. Everything else a step does (env step, acting, replay, ReLU,
Adam, autograd bookkeeping, Python) counts against the achieved figure.

Variants alternate inside each repeat and the roofline is re-measured in every repeat, so that
ratios compare measurements made under the same load (the machine may be shared); medians are
reported with the load average. Speed targets are checked here, not in unit tests.

    python tools/bench_train.py [--env uavsim/Pursuit-v0] [--steps 1600] [--learning-starts 1000]
                                [--repeats 3] [--variants ours sb3 ours-bf16] [--threads 1]
                                [--profile 100]   # torch-profiler table of ours' update, then exit
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from collections import Counter
from typing import Iterable

import gymnasium as gym
import numpy as np
import torch
from agents.cpu import cpu_model  # torch-free

TARGET_VS_SB3 = 2.0
"""Target: ours (float32) >= 2.0x SB3 TD3 steps/s, same env and hyperparameters."""
TARGET_ROOFLINE = 0.70
"""Target: ours (float32) >= 70 % of the matmul roofline of one training step."""

SKIP_UPDATES = 50
"""The clock starts this many steps after learning_starts: first updates pay one-off costs
(optimizer state allocation, MKL's first calls) that a long run does not."""

Shape = tuple[int, int, int]  # (M, K, N): an (M, K) @ (K, N) product


class StepClock(gym.Wrapper):
    """Stamps the wall clock and this process's CPU time at step ``start`` and at every later step."""

    def __init__(self, env: gym.Env, start: int) -> None:
        super().__init__(env)
        self.start, self.steps = start, 0
        self.t_start = self.t_last = self.c_start = self.c_last = 0.0

    def step(self, action):
        out = self.env.step(action)
        self.steps += 1
        now, cpu = time.perf_counter(), time.process_time()
        if self.steps == self.start:
            self.t_start, self.c_start = now, cpu
        self.t_last, self.c_last = now, cpu
        return out

    def rate(self) -> tuple[float, float]:
        """(steps per wall second, steps per CPU second) over the training phase."""
        n = self.steps - self.start
        return n / (self.t_last - self.t_start), n / (self.c_last - self.c_start)


# ----------------------------------------------------------------------------- the roofline
def _mlp_matmuls(widths: list[int], batch: int, *, copies: int, forward: bool, weight_grads: bool,
                 input_grad_first: bool, input_grads: bool) -> Counter[Shape]:
    """The matmuls of an MLP with layer widths ``widths`` at batch ``batch`` (``copies`` of it)."""
    out: Counter[Shape] = Counter()
    for i, (fan_in, fan_out) in enumerate(zip(widths[:-1], widths[1:])):
        if forward:
            out[(batch, fan_in, fan_out)] += copies  # y = x W
        if weight_grads:
            out[(fan_in, batch, fan_out)] += copies  # dW = x^T dy
        if input_grads and (i > 0 or input_grad_first):
            out[(batch, fan_out, fan_in)] += copies  # dx = dy W^T
    return out


def step_matmuls(obs_dim: int, act_dim: int, hidden: Iterable[int], batch: int = 256,
                 policy_delay: int = 2) -> dict[Shape, float]:
    """Every matmul of one TD3 gradient step, as {shape: times per step} (the actor part / d).

    Critic update (every step): target actor and both target critics forward on o'; both
    critics forward on (o, a); their backward (weight gradients; input gradients below the
    first layer only, as (o, a) needs none). Actor update (every d-th step): actor forward,
    Q_1 forward on (o, pi(o)), Q_1 backward for input gradients only (down to the action
    input, so the first layer too), the actor's backward (weight gradients; input gradients
    below its first layer).
    """
    hidden = list(hidden)
    actor = [obs_dim, *hidden, act_dim]
    critic = [obs_dim + act_dim, *hidden, 1]
    per_step: Counter[Shape] = Counter()
    per_step += _mlp_matmuls(actor, batch, copies=1, forward=True, weight_grads=False, input_grad_first=False, input_grads=False)
    per_step += _mlp_matmuls(critic, batch, copies=2, forward=True, weight_grads=False, input_grad_first=False, input_grads=False)
    per_step += _mlp_matmuls(critic, batch, copies=2, forward=True, weight_grads=True, input_grad_first=False, input_grads=True)
    delayed: Counter[Shape] = Counter()
    delayed += _mlp_matmuls(actor, batch, copies=1, forward=True, weight_grads=True, input_grad_first=False, input_grads=True)
    delayed += _mlp_matmuls(critic, batch, copies=1, forward=True, weight_grads=False, input_grad_first=True, input_grads=True)
    total = {s: float(n) for s, n in per_step.items()}
    for s, n in delayed.items():
        total[s] = total.get(s, 0.0) + n / policy_delay
    return total


def gemm_seconds(shape: Shape, rounds: int = 7, min_time: float = 0.01) -> tuple[float, str]:
    """Best CPU seconds per (M, K) @ (K, N) float32 product on one thread: torch.mm or numpy.matmul.

    CPU time (``time.process_time``), not wall time: on a shared machine the wall clock also
    counts the time other processes held the core.
    """
    m, k, n = shape
    rng = np.random.default_rng(0)
    a, b = rng.standard_normal((m, k), dtype=np.float32), rng.standard_normal((k, n), dtype=np.float32)
    out = np.empty((m, n), np.float32)
    ta, tb, tout = torch.from_numpy(a), torch.from_numpy(b), torch.from_numpy(out)
    kernels = {"torch": lambda: torch.mm(ta, tb, out=tout), "numpy": lambda: np.matmul(a, b, out=out)}
    best: tuple[float, str] = (float("inf"), "")
    for name, f in kernels.items():
        f()
        reps = 1
        while True:  # calibrate: enough calls for min_time
            t = time.process_time()
            for _ in range(reps):
                f()
            dt = time.process_time() - t
            if dt >= min_time / 4:
                break
            reps *= 4
        reps = max(1, int(reps * min_time / max(dt, 1e-9)))
        for _ in range(rounds):
            t = time.process_time()
            for _ in range(reps):
                f()
            best = min(best, ((time.process_time() - t) / reps, name))
    return best


def measure_roofline(matmuls: dict[Shape, float]) -> tuple[float, float, dict[Shape, tuple[float, str]]]:
    """(FLOP per step, roofline seconds per step, {shape: (seconds, kernel)})."""
    times = {s: gemm_seconds(s) for s in matmuls}
    flops = sum(2 * m * k * n * c for (m, k, n), c in matmuls.items())
    seconds = sum(times[s][0] * c for s, c in matmuls.items())
    return flops, seconds, times


# ----------------------------------------------------------------------------- the agents
def run_ours(env_id: str, steps: int, learning_starts: int, bf16: bool, seed: int) -> tuple[tuple[float, float], str]:
    """((wall, CPU) steps/s, the precision the update actually ran in)."""
    from agents import TD3, make_config, train

    env = StepClock(gym.make(env_id), learning_starts + SKIP_UPDATES)
    agent = TD3(env.observation_space, env.action_space,
                make_config("td3", {"learning_starts": learning_starts, "bf16": bf16}), seed=seed)
    with tempfile.TemporaryDirectory() as out:
        train(env, agent, out, episodes=10**9, seed=seed, max_total_steps=steps, checkpoint_every=0,
              show_progress=False, tensorboard=False, save_replay=False)
    used = "bf16" if getattr(agent, "bf16_active", bf16) else "float32"
    return env.rate(), used


def run_sb3(env_id: str, steps: int, learning_starts: int, seed: int) -> tuple[float, float]:
    from stable_baselines3 import TD3 as SB3TD3
    from stable_baselines3.common.noise import NormalActionNoise

    env = StepClock(gym.make(env_id), learning_starts + SKIP_UPDATES)
    n = env.action_space.shape[0]
    model = SB3TD3("MlpPolicy", env, learning_rate=3e-4, buffer_size=1_000_000, learning_starts=learning_starts,
                   batch_size=256, tau=0.005, gamma=0.99, train_freq=1, gradient_steps=1,
                   action_noise=NormalActionNoise(np.zeros(n), 0.1 * np.ones(n)), policy_delay=2,
                   target_policy_noise=0.2, target_noise_clip=0.5, policy_kwargs={"net_arch": [400, 300]},
                   device="cpu", seed=seed, verbose=0)
    model.learn(total_timesteps=steps)
    return env.rate()


def profile_update(env_id: str, updates: int, seed: int) -> None:
    """torch-profiler table of ``updates`` gradient steps of ours (after 20 warm-up updates)."""
    from torch.profiler import ProfilerActivity, profile

    from agents import TD3, make_config

    env = gym.make(env_id)
    agent = TD3(env.observation_space, env.action_space, make_config("td3", {"learning_starts": 0}), seed=seed)
    obs, _ = env.reset(seed=seed)
    for _ in range(2000):
        action = agent.random_action()
        next_obs, reward, terminated, truncated, _ = env.step(action)
        agent.store(obs, action, reward, next_obs, terminated)
        obs = next_obs if not (terminated or truncated) else env.reset()[0]
    for _ in range(20):
        agent.update()
    t = time.perf_counter()
    for _ in range(updates):
        agent.update()
    plain = (time.perf_counter() - t) / updates
    with profile(activities=[ProfilerActivity.CPU], record_shapes=True) as prof:
        for _ in range(updates):
            agent.update()
    print(prof.key_averages(group_by_input_shape=True).table(sort_by="self_cpu_time_total", row_limit=30,
                                                             max_name_column_width=28, max_shapes_column_width=70))
    print(f"one update, unprofiled: {plain * 1e3:.2f} ms; load average {_load()}")


def _load() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())




def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--env", default="uavsim/Pursuit-v0")
    p.add_argument("--steps", type=int, default=1600)
    p.add_argument("--learning-starts", type=int, default=1000)
    p.add_argument("--threads", type=int, nargs="+", default=[1])
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--variants", nargs="+", default=["ours", "sb3"], choices=["ours", "ours-bf16", "sb3"])
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--profile", type=int, default=0, metavar="N",
                   help="print a torch-profiler table of N updates of ours and exit")
    args = p.parse_args(argv)
    if args.env.startswith("uavsim/"):
        import uavsim  # noqa: F401  (registers the pursuit env)
    if args.profile:
        torch.set_num_threads(args.threads[0])
        profile_update(args.env, args.profile, args.seed)
        return 0
    if args.steps <= args.learning_starts + SKIP_UPDATES + 10:
        p.error("--steps must exceed --learning-starts")

    probe = gym.make(args.env)
    obs_dim, act_dim = probe.observation_space.shape[0], probe.action_space.shape[0]
    probe.close()
    matmuls = step_matmuls(obs_dim, act_dim, (400, 300), 256, 2)
    try:
        from agents.cpu import bf16_support

        bf16_line = bf16_support().describe()
    except ImportError:
        bf16_line = "bf16 detection unavailable"
    loads: list[str] = [_load()]
    results: dict[tuple[int, str], list[tuple[float, float]]] = {}
    roofs: dict[int, list[float]] = {}
    precision: dict[str, str] = {}
    shape_times: dict[Shape, list[float]] = {}
    flops = 0.0
    for threads in args.threads:
        torch.set_num_threads(threads)
        for rep in range(args.repeats):
            flops, roof, times = measure_roofline(matmuls)
            roofs.setdefault(threads, []).append(roof)
            for s, (sec, _) in times.items():
                shape_times.setdefault(s, []).append(sec)
            print(f"  threads {threads} roofline   repeat {rep + 1}: {roof * 1e3:6.2f} CPU ms/step "
                  f"({flops / roof / 1e9:5.1f} GFLOP/s)  load {_load()}", file=sys.stderr)
            for variant in args.variants:
                if variant == "sb3":
                    rate = run_sb3(args.env, args.steps, args.learning_starts, args.seed)
                else:
                    rate, used = run_ours(args.env, args.steps, args.learning_starts, variant == "ours-bf16", args.seed)
                    precision[variant] = used
                results.setdefault((threads, variant), []).append(rate)
                print(f"  threads {threads} {variant:<10} repeat {rep + 1}: {rate[0]:7.1f} steps/s wall, "
                      f"{rate[1]:7.1f} per CPU s  load {_load()}", file=sys.stderr)
            loads.append(_load())

    print(f"\n{args.env}, {args.steps - args.learning_starts - SKIP_UPDATES} timed training steps after "
          f"{args.learning_starts} warm-up + {SKIP_UPDATES} untimed, "
          f"B=256, 400-300, torch {torch.__version__}, median of {args.repeats}")
    print(f"CPU: {cpu_model()}, {os.cpu_count()} CPUs, torch capability {torch.backends.cpu.get_cpu_capability()}; {bf16_line}")
    print(f"load average (1/5/15 min) at start and after each repeat: {' | '.join(loads)}")
    print(f"one training step = {flops / 1e9:.3f} GFLOP of matmuls ({len(matmuls)} shapes), best kernel per shape:")
    for (m, k, n), count in sorted(matmuls.items(), key=lambda kv: -kv[0][0] * kv[0][1] * kv[0][2] * kv[1]):
        sec = statistics.median(shape_times[(m, k, n)])
        print(f"    {m:>4}x{k:<4}@ {k:>4}x{n:<4} x{count:4.1f}/step  {sec * 1e6:8.1f} us  "
              f"{2 * m * k * n / sec / 1e9:6.1f} GFLOP/s")
    print("steps/s: per wall second, and per CPU second of this process (robust to other load); "
          "roofline and targets use CPU time")
    print(f"{'threads':>7}  {'variant':<10} {'wall/s':>7}  {'CPU/s':>7}  {'CPU ms':>7}  {'vs sb3':>7}  "
          f"{'of roofline':>11}  precision")
    verdicts = []
    for threads in args.threads:
        roof = statistics.median(roofs[threads])
        print(f"{threads:>7}  {'roofline':<10} {'':>7}  {1 / roof:7.1f}  {roof * 1e3:7.2f}  {'':>7}  {'100%':>11}  "
              f"float32 matmuls only ({flops / roof / 1e9:.1f} GFLOP/s)")
        base = statistics.median(r[1] for r in results[(threads, "sb3")]) if (threads, "sb3") in results else None
        for variant in args.variants:
            wall = statistics.median(r[0] for r in results[(threads, variant)])
            rate = statistics.median(r[1] for r in results[(threads, variant)])
            ratio = rate / base if base else None
            achieved = roof * rate
            print(f"{threads:>7}  {variant:<10} {wall:7.1f}  {rate:7.1f}  {1e3 / rate:7.2f}  "
                  f"{f'{ratio:6.2f}x' if ratio else '      -':>7}  {achieved:10.0%}  {precision.get(variant, 'float32')}")
            if variant == "ours" and threads == 1:
                if ratio is not None:
                    verdicts.append(f"ours >= {TARGET_VS_SB3}x SB3: {'MET' if ratio >= TARGET_VS_SB3 else 'MISSED'} ({ratio:.2f}x)")
                verdicts.append(f"ours >= {TARGET_ROOFLINE:.0%} of roofline: "
                                f"{'MET' if achieved >= TARGET_ROOFLINE else 'MISSED'} ({achieved:.0%})")
    for v in verdicts:
        print("target: " + v)
    return 0


if __name__ == "__main__":
    sys.exit(main())
