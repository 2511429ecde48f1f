"""Evaluation speed: today's sequential `uavsim evaluate` path vs batched evaluation, side by side.

Variants (each evaluates the same ``--episodes`` on ``--scenario`` with the shipped ``--model``):

  sequential-torch   what `uavsim evaluate` ran before batching: one env, one episode after the
                     other, the torch actor (agents.load_policy) on one observation per step
                     (uavsim.app.evaluation.batched.evaluate_sequential, agents.rollout.batch_policy)
  sequential-numpy   the same with the numpy actor (agents.numpy_policy), episode i seeded
                     seed + i (uavsim.app.evaluation.batched.evaluate_sequential)
  batched            uavsim.app.evaluation.batched.evaluate_batched: --n-envs envs per process, one
                     actor call per step for all live episodes, in this process
  batched-workers    the same in --workers forked processes (0 = one per CPU)

Reported per variant: wall seconds, CPU seconds of this process and its children
(``os.times``), and the speed-up over sequential-torch in wall time. The target:
batched-workers >= 8x sequential-torch on 1000 episodes of complex. The default --model is
models/mptd3-simple (the value-clipping agent); the figures in docs/BENCHMARK_EVAL.md were
measured on the norm-clipped actor, --model models/mptd3-norm-simple/actor.pt. The machine may be shared:
the load average is printed with every figure; variants run back to back in one invocation. The
batched variants also check that they reproduce sequential-numpy's result exactly.

    python tools/bench_eval.py [--episodes 1000] [--scenario complex] [--n-envs 32] [--workers 0]
                               [--variants sequential-torch sequential-numpy batched batched-workers]
"""
from __future__ import annotations

import argparse
import functools
import os
import sys
import time
from pathlib import Path

import gymnasium as gym
from agents.cpu import cpu_model  # torch-free

TARGET_SPEEDUP = 8.0
ROOT = Path(__file__).resolve().parents[1]
VARIANTS = ("sequential-torch", "sequential-numpy", "batched", "batched-workers")


def _load() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def _cpu() -> float:
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system




def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--episodes", type=int, default=1000)
    p.add_argument("--scenario", default="complex")
    p.add_argument("--model", default=str(ROOT / "models" / "mptd3-simple" / "actor.pt"))
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--n-envs", type=int, default=32)
    p.add_argument("--workers", type=int, default=0, help="processes for batched-workers (0 = one per CPU)")
    p.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=VARIANTS)
    p.add_argument("--threads", type=int, default=1, help="torch threads (the torch actor)")
    args = p.parse_args(argv)

    import torch

    import uavsim  # noqa: F401
    from agents import load_policy
    from agents.numpy_policy import NumpyPolicy
    from uavsim.app.evaluation import batched

    torch.set_num_threads(args.threads)
    torch_policy = load_policy(args.model)
    numpy_policy = NumpyPolicy.from_policy(torch_policy)
    make_env = functools.partial(gym.make, "uavsim/Pursuit-v0", scenario=args.scenario)
    workers = (os.cpu_count() or 1) if args.workers == 0 else args.workers

    rows, results = [], {}
    print(f"{args.episodes} episodes of {args.scenario}, model {Path(args.model).parent.name}, "
          f"n_envs {args.n_envs}, workers {workers}; {cpu_model()}, {os.cpu_count()} CPUs", file=sys.stderr)
    for variant in args.variants:
        load_before = _load()
        t, c = time.perf_counter(), _cpu()
        if variant == "sequential-torch":
            from agents.rollout import batch_policy

            result = batched.evaluate_sequential(batch_policy(torch_policy), make_env(), episodes=args.episodes,
                                                 seed=args.seed)
        elif variant == "sequential-numpy":
            result = batched.evaluate_sequential(numpy_policy, make_env(), episodes=args.episodes, seed=args.seed)
        else:
            result = batched.evaluate_batched(numpy_policy, make_env, episodes=args.episodes, seed=args.seed,
                                                 n_envs=args.n_envs, workers=1 if variant == "batched" else workers)
        wall, cpu = time.perf_counter() - t, _cpu() - c
        results[variant] = result
        steps = result.mean_steps * result.episodes
        rows.append((variant, wall, cpu, steps, load_before, _load()))
        print(f"  {variant:<17} {wall:8.1f} s wall {cpu:8.1f} s CPU  {wall / steps * 1e6:6.0f} us/step  "
              f"success {result.success_rate:.1%}  load {_load()}", file=sys.stderr)

    base = next((r[1] for r in rows if r[0] == "sequential-torch"), None)
    print(f"\n{args.episodes} episodes on {args.scenario} ({Path(args.model).parent.name}), seed {args.seed}; "
          f"{cpu_model()}, {os.cpu_count()} CPUs; n_envs {args.n_envs}, workers {workers}")
    print(f"{'variant':<17} {'wall s':>8} {'CPU s':>8} {'us/step':>8} {'speed-up':>9}  success  load before -> after")
    for variant, wall, cpu, steps, before, after in rows:
        speed = f"{base / wall:8.2f}x" if base else "        -"
        r = results[variant]
        print(f"{variant:<17} {wall:8.1f} {cpu:8.1f} {wall / steps * 1e6:8.0f} {speed}  {r.success_rate:6.1%}  "
              f"{before} -> {after}")
    if "sequential-numpy" in results:
        for variant in ("batched", "batched-workers"):
            if variant in results:
                same = results[variant] == results["sequential-numpy"]
                print(f"{variant} result identical to sequential-numpy: {same}")
    if base and "batched-workers" in results:
        speed = base / next(r[1] for r in rows if r[0] == "batched-workers")
        print(f"target: batched >= {TARGET_SPEEDUP:.0f}x sequential-torch: "
              f"{'MET' if speed >= TARGET_SPEEDUP else 'MISSED'} ({speed:.2f}x)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
