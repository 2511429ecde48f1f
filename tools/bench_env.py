"""Env step speed: uavsim on simple, complex and generated-1000 against Gymnasium's Pendulum-v1.

    python tools/bench_env.py [--steps 5000] [--repeats 15]

Every env is built with ``gymnasium.make`` (so the standard wrappers are included), driven by
random actions sampled beforehand from its own action space (seeded), and reset whenever an
episode ends (the resets are inside the timing). Each env is timed ``--repeats`` times,
interleaved round-robin so that load drifts hit all of them alike. Times are the CPU time of
this thread (``time.thread_time``), which other processes on a shared machine barely disturb;
the median wall time is shown beside it. The table also gives the mean episode length and how
much of a step goes to ``uavsim.scenario.spawn.sample_spawns`` at the resets (diagnostic only), and the
CPU model and load average. Targets: a step on simple costs at most 2.5x a Pendulum-v1 step,
and a step on generated-1000 at most 1.8x a step on simple. Prints FAIL and exits 1 if one is
missed. ``UAVSIM_FAST=0`` measures the plain path (no caches, public Pymunk API only).
"""
from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import time

import gymnasium as gym
import numpy as np

import uavsim
import uavsim.env as uavsim_env
from uavsim import chipmunk
from agents.cpu import cpu_model  # torch-free

TARGET_SIMPLE_VS_PENDULUM = 2.5
TARGET_1000_VS_SIMPLE = 1.8
CASES = [("Pendulum-v1", "Pendulum-v1", {}),
         ("simple", uavsim.ENV_ID, {"scenario": "simple"}),
         ("complex", uavsim.ENV_ID, {"scenario": "complex"}),
         ("generated-1000", uavsim.ENV_ID, {"scenario": "generated-1000"})]


class SpawnTimer:
    """Wraps ``uavsim.env.sample_spawns`` (the scenario helper's sampler, called once per reset)
    to report how much of a step's cost is spawn sampling; the verdict uses the full time."""

    def __init__(self) -> None:
        self.seconds = 0.0
        self._inner = uavsim_env.sample_spawns

    def __call__(self, *args):
        t0 = time.thread_time()
        out = self._inner(*args)
        self.seconds += time.thread_time() - t0
        return out


def make_runner(env_id: str, kwargs: dict, steps: int):
    env = gym.make(env_id, **kwargs)
    env.action_space.seed(0)
    actions = [env.action_space.sample() for _ in range(steps)]
    env.reset(seed=0)
    state = {"episodes": 0, "steps": 0}

    def run() -> tuple[float, float]:
        step, reset = env.step, env.reset
        c0, t0 = time.thread_time(), time.perf_counter()
        for a in actions:
            _, _, term, trunc, _ = step(a)
            if term or trunc:
                reset()
                state["episodes"] += 1
        c1, t1 = time.thread_time(), time.perf_counter()
        state["steps"] += steps
        return (c1 - c0) / steps, (t1 - t0) / steps

    return run, state




def load_average() -> str:
    try:
        return " ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:
        return "unknown"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=5000, help="steps per timed run")
    ap.add_argument("--repeats", type=int, default=15, help="timed runs per env (median reported)")
    args = ap.parse_args(argv)

    spawn_timer = uavsim_env.sample_spawns = SpawnTimer()
    runners = {name: make_runner(env_id, kw, args.steps) for name, env_id, kw in CASES}
    for run, _ in runners.values():  # warm-up (also the passive env checker's first step)
        run()
    times: dict[str, list[float]] = {name: [] for name in runners}
    walls: dict[str, list[float]] = {name: [] for name in runners}
    spawn_s = {name: 0.0 for name in runners}
    for _ in range(args.repeats):
        for name, (run, _) in runners.items():
            before = spawn_timer.seconds
            cpu, wall = run()
            times[name].append(cpu)
            walls[name].append(wall)
            spawn_s[name] += spawn_timer.seconds - before
    med = {name: statistics.median(t) for name, t in times.items()}
    wall_med = {name: statistics.median(t) for name, t in walls.items()}

    pend, simple = med["Pendulum-v1"], med["simple"]
    print(f"python {platform.python_version()}, numpy {np.__version__}, gymnasium {gym.__version__}, "
          f"{platform.machine()}; {args.steps} steps x {args.repeats} runs per env, median")
    print(f"CPU {cpu_model()}, {os.cpu_count()} logical CPUs, load average {load_average()}; "
          f"fast path {'on' if chipmunk.FAST else 'off (UAVSIM_FAST=0)'}")
    print(f"{'env':<16}{'us/step':>9}{'steps/s':>9}{'x Pendulum':>12}{'x simple':>10}{'wall us/step':>14}"
          f"{'steps/episode':>15}{'spawns us/step':>16}")
    for name in runners:
        t, st = med[name], runners[name][1]
        spawn_us = spawn_s[name] / (args.steps * args.repeats) * 1e6
        print(f"{name:<16}{t * 1e6:>9.2f}{1 / t:>9.0f}{t / pend:>12.2f}{t / simple:>10.2f}{wall_med[name] * 1e6:>14.2f}"
              f"{st['steps'] / max(1, st['episodes']):>15.0f}{spawn_us:>16.2f}")
    ok = True
    r1, r2 = simple / pend, med["generated-1000"] / simple
    for label, ratio, target in (("simple / Pendulum-v1", r1, TARGET_SIMPLE_VS_PENDULUM),
                                 ("generated-1000 / simple", r2, TARGET_1000_VS_SIMPLE)):
        verdict = "ok" if ratio <= target else "FAIL"
        ok &= ratio <= target
        print(f"{label:<26} {ratio:5.2f} (target <= {target}) {verdict}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
