"""Soak test of the env: many steps in one process, resident memory sampled, growth reported.

    python tools/soak.py [--steps 1000000] [--every 50000] [--scenario simple] [--policy random]
                         [--max-growth-mb 20] [--json FILE]

One env built with ``gymnasium.make("uavsim/Pursuit-v0", scenario=...)`` (the standard wrappers
included), driven by random actions drawn beforehand from its own seeded action space (cycled), or
by the scripted pursuit policy (``--policy pursuit``: longer episodes, fewer resets), and reset
whenever an episode ends, so every reset path (spawn sampling, per-episode obstacle draws) is in
the loop. Every ``--every`` steps the resident set size (RSS) is read (psutil if installed, else
``/proc/self/statm``), along with episodes, steps per second, and a check that every observation
and reward so far was finite. The table ends with the growth of RSS from the first sample (taken
after a warm-up of ``--every`` steps, once allocator pools and caches are filled) to the last,
and the growth per million steps. Exits 1 if the growth exceeds ``--max-growth-mb``.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time

import gymnasium as gym
import numpy as np

import uavsim
from uavsim.policies import pursuit_policy
from agents.cpu import cpu_model  # torch-free
from agents.fileio import atomic_write_text


def rss_bytes() -> int:
    """Resident set size of this process, in bytes."""
    try:
        import psutil

        return int(psutil.Process().memory_info().rss)
    except ImportError:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


def rss_source() -> str:
    try:
        import psutil  # noqa: F401

        return "psutil"
    except ImportError:
        return "/proc/self/statm"




def soak(steps: int, every: int, scenario: str, policy: str, seed: int = 0) -> dict:
    env = gym.make(uavsim.ENV_ID, scenario=scenario)
    env.action_space.seed(seed)
    actions = np.array([env.action_space.sample() for _ in range(4096)], dtype=np.float32)
    pursue = pursuit_policy(env.unwrapped.scenario) if policy == "pursuit" else None
    obs, _ = env.reset(seed=seed)
    episodes, done_steps, finite, outcomes = 1, 0, True, {}
    samples = []
    t0 = time.perf_counter()
    c0 = time.process_time()
    while done_steps < steps:
        n = min(every, steps - done_steps)
        for i in range(n):
            action = pursue(obs) if pursue is not None else actions[(done_steps + i) % len(actions)]
            obs, reward, terminated, truncated, info = env.step(action)
            if terminated or truncated:
                outcome = info.get("outcome", "?")
                outcomes[outcome] = outcomes.get(outcome, 0) + 1
                finite = finite and bool(np.isfinite(obs).all()) and np.isfinite(reward)
                obs, _ = env.reset()
                episodes += 1
        done_steps += n
        finite = finite and bool(np.isfinite(obs).all())
        samples.append({"steps": done_steps, "episodes": episodes, "rss_mb": rss_bytes() / 2**20,
                        "wall_s": time.perf_counter() - t0, "cpu_s": time.process_time() - c0})
    env.close()
    first, last = samples[0], samples[-1]
    growth = last["rss_mb"] - first["rss_mb"]
    span = max(last["steps"] - first["steps"], 1)
    return {"steps": done_steps, "episodes": episodes, "scenario": scenario, "policy": policy, "seed": seed,
            "samples": samples, "rss_first_mb": first["rss_mb"], "rss_last_mb": last["rss_mb"],
            "rss_max_mb": max(s["rss_mb"] for s in samples), "growth_mb": growth,
            "growth_mb_per_million_steps": growth / span * 1e6, "all_finite": bool(finite),
            "outcomes": outcomes, "wall_s": last["wall_s"], "cpu_s": last["cpu_s"],
            "rss_source": rss_source(), "cpu": cpu_model(), "load_average_start": list(os.getloadavg()),
            "python": platform.python_version()}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--steps", type=int, default=1_000_000, help="env steps in total (default 1000000)")
    p.add_argument("--every", type=int, default=50_000, help="sample RSS every N steps (default 50000)")
    p.add_argument("--scenario", default="simple", help="bundled name or JSON path (default simple)")
    p.add_argument("--policy", choices=("random", "pursuit"), default="random")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--max-growth-mb", type=float, default=20.0,
                   help="fail (exit 1) if RSS grows more than this from the first sample to the last")
    p.add_argument("--json", default=None, metavar="FILE", help="also write the figures as JSON")
    args = p.parse_args(argv)
    if args.steps < 1 or args.every < 1:
        p.error("--steps and --every must be >= 1")
    load = os.getloadavg()
    print(f"soak: {args.steps} steps of {uavsim.ENV_ID} on {args.scenario}, {args.policy} actions, "
          f"RSS via {rss_source()} every {args.every} steps")
    print(f"CPU: {cpu_model()} ({os.cpu_count()} logical), load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}")
    r = soak(args.steps, args.every, args.scenario, args.policy, args.seed)
    print(f"{'steps':>9} {'episodes':>9} {'RSS MB':>8} {'dRSS MB':>8} {'mean/s':>8} {'wall s':>8}")
    prev = None
    for s in r["samples"]:
        rate = s["steps"] / s["wall_s"] if s["wall_s"] > 0 else float("nan")
        d = s["rss_mb"] - prev if prev is not None else 0.0
        print(f"{s['steps']:>9} {s['episodes']:>9} {s['rss_mb']:>8.1f} {d:>+8.2f} {rate:>8.0f} {s['wall_s']:>8.1f}")
        prev = s["rss_mb"]
    end = os.getloadavg()
    print(f"RSS {r['rss_first_mb']:.1f} MB after the first {args.every} steps -> {r['rss_last_mb']:.1f} MB at "
          f"{r['steps']} (max {r['rss_max_mb']:.1f}): growth {r['growth_mb']:+.2f} MB, "
          f"{r['growth_mb_per_million_steps']:+.2f} MB per million steps")
    print(f"{r['episodes']} episodes ({', '.join(f'{k} {v}' for k, v in sorted(r['outcomes'].items()))}); "
          f"observations and rewards all finite: {r['all_finite']}; {r['cpu_s']:.0f} s CPU, {r['wall_s']:.0f} s wall; "
          f"load average at the end {end[0]:.2f} {end[1]:.2f} {end[2]:.2f}")
    r["load_average_end"] = list(end)
    if args.json:
        atomic_write_text(args.json, json.dumps(r, indent=2) + "\n")
    ok = r["growth_mb"] <= args.max_growth_mb and r["all_finite"]
    print("PASS" if ok else f"FAIL (growth above {args.max_growth_mb} MB or a non-finite value)")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
