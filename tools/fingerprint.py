"""Fingerprints of what the code does, to show a refactoring changed nothing.

    python tools/fingerprint.py --out before.json          # on the old code
    python tools/fingerprint.py --out after.json           # on the new code
    python tools/fingerprint.py --compare before.json after.json

Each entry is a SHA-256 of one behaviour, taken through the public surfaces only (``gymnasium.make``,
the ``uavsim`` commands, ``agents.load_policy``), so the fingerprints mean the same before and after
modules move: seeded episodes of every bundled map under the scripted and a seeded random policy,
``uavsim evaluate`` of a shipped agent (batched and ``--sequential``) and of the planner, a short
training run from scratch and one from ``--init-from`` (every metrics column but the clock, and
the weights of the final checkpoint), a recorded GIF, a small density benchmark, and the
diagnosis. Wall-clock fields are left out. Floats are hashed as their exact bytes, so any change of
rounding shows.
"""
from __future__ import annotations

import argparse
import csv
import hashlib
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
CLOCK_KEYS = {"elapsed_s", "wall_s", "seconds", "steps_per_s", "time_s", "created", "date", "duration_s",
              "wall_time", "env_steps_per_s", "timestamp", "when"}


def _h(*parts) -> str:
    d = hashlib.sha256()
    for p in parts:
        if isinstance(p, np.ndarray):
            d.update(np.ascontiguousarray(p).tobytes())
        elif isinstance(p, bytes):
            d.update(p)
        else:
            d.update(repr(p).encode())
    return d.hexdigest()[:16]


def _strip(obj):
    if isinstance(obj, dict):
        return {k: _strip(v) for k, v in obj.items() if k not in CLOCK_KEYS and "time" not in k
                and not k.endswith("_s") and "path" not in k and k not in ("out", "file", "files")}
    if isinstance(obj, list):
        return [_strip(v) for v in obj]
    if isinstance(obj, str):  # a file of the checkout: the same wherever the checkout lies
        return obj.replace(str(ROOT), "<checkout>")
    return obj


def episodes() -> dict[str, str]:
    import gymnasium as gym

    import uavsim  # noqa: F401  (registers the env)
    from uavsim.policies import PursuitPolicy

    out = {}
    for name in ("simple", "complex", "simple-walls", "complex-walls", "simple-kT30-walls",
                 "family-dense-kT30-walls", "generated-1000"):
        for kind in ("pursuit", "random"):
            env = gym.make("uavsim/Pursuit-v0", scenario=name)
            rng = np.random.default_rng(7)
            parts = []
            for ep in range(3):
                obs, info = env.reset(seed=100 + ep)
                policy = PursuitPolicy(env.unwrapped.scenario) if kind == "pursuit" else None
                parts += [obs, np.asarray(info["pursuer"]), np.asarray(info["evader"]), env.unwrapped.obstacles]
                for _ in range(500):
                    a = policy(obs) if policy else rng.uniform(-1, 1, 2).astype(np.float32)
                    obs, r, term, trunc, info = env.step(a)
                    parts += [obs, np.float64(r), np.asarray(info["lidar"]), repr(sorted(info["reward_terms"].items()))]
                    if term or trunc:
                        parts.append(info["outcome"])
                        break
            env.close()
            out[f"episodes/{name}/{kind}"] = _h(*parts)
    return out


def _run(args: list[str], cwd: Path) -> None:
    env = dict(os.environ, PYTHONHASHSEED="0")
    res = subprocess.run([sys.executable, "-m", "uavsim", *args], cwd=cwd, env=env,
                         capture_output=True, text=True)
    if res.returncode != 0:
        raise SystemExit(f"uavsim {' '.join(args)} failed:\n{res.stdout}\n{res.stderr}")


def _json(path: Path) -> str:
    return _h(json.dumps(_strip(json.loads(path.read_text())), sort_keys=True))


def _metrics(path: Path) -> str:
    with path.open() as f:
        rows = list(csv.reader(f))
    drop = {i for i, c in enumerate(rows[0]) if c in CLOCK_KEYS or "time" in c or c.endswith("_s")}
    return _h([[v for i, v in enumerate(r) if i not in drop] for r in rows])


def _weights(path: Path) -> str:
    import torch

    ckpt = torch.load(path, map_location="cpu", weights_only=False)
    parts = []

    def walk(prefix, obj):
        if isinstance(obj, torch.Tensor):
            parts.extend([prefix, obj.detach().numpy()])
        elif isinstance(obj, dict):
            for k in sorted(obj, key=str):
                if "time" in str(k) or str(k) in CLOCK_KEYS:
                    continue
                walk(f"{prefix}/{k}", obj[k])
    walk("", ckpt)
    return _h(*parts)


def commands(tmp: Path) -> dict[str, str]:
    out = {}
    for mode in ("batched", "sequential"):
        f = tmp / f"eval-{mode}.json"
        _run(["evaluate", "mptd3-simple", "--scenario", "complex", "--episodes", "24", "--seed", "5",
              "--no-progress", "--out", str(f)] + (["--sequential"] if mode == "sequential" else []), ROOT)
        out[f"evaluate/{mode}"] = _json(f)
    f = tmp / "eval-walls.json"
    _run(["evaluate", "mptd3-kT30-walls-simple", "--scenario", "simple", "--episodes", "16", "--seed", "9",
          "--no-progress", "--out", str(f)], ROOT)
    out["evaluate/walls-agent"] = _json(f)
    f = tmp / "eval-planner.json"
    _run(["evaluate", "--policy", "planner", "--scenario", "complex-walls", "--episodes", "6", "--seed", "3",
          "--no-progress", "--out", str(f)], ROOT)
    out["evaluate/planner"] = _json(f)
    f = tmp / "eval-pursuit.json"
    _run(["evaluate", "--policy", "pursuit", "--scenario", "complex", "--episodes", "10", "--seed", "3",
          "--no-progress", "--out", str(f)], ROOT)
    out["evaluate/pursuit"] = _json(f)

    run = tmp / "train"
    _run(["train", "--episodes", "6", "--seed", "2", "--set", "learning_starts=300", "--out", str(run),
          "--no-progress", "--no-tensorboard", "--checkpoint-every", "3", "--eval-every", "3",
          "--eval-episodes", "3"], ROOT)
    out["train/metrics"] = _metrics(run / "metrics.csv")
    out["train/evaluations"] = _metrics(run / "evaluations.csv")
    out["train/checkpoint"] = _weights(run / "checkpoint.pt")
    _run(["train", "--resume", str(run), "--episodes", "8", "--no-progress", "--no-tensorboard"], ROOT)
    out["train/resumed-metrics"] = _metrics(run / "metrics.csv")
    out["train/resumed-checkpoint"] = _weights(run / "checkpoint.pt")
    ft = tmp / "finetune"
    _run(["train", "--init-from", "mptd3-kT30-walls-simple", "--scenario", "complex-walls", "--episodes", "3",
          "--seed", "4", "--set", "learning_starts=200", "--out", str(ft), "--no-progress", "--no-tensorboard"], ROOT)
    out["train/init-from-metrics"] = _metrics(ft / "metrics.csv")
    out["train/init-from-checkpoint"] = _weights(ft / "checkpoint.pt")

    gif = tmp / "flight.gif"
    _run(["record", "mptd3-simple", "--scenario", "complex", "--episodes", "1", "--seed", "7", "--out", str(gif)], ROOT)
    out["record/gif"] = _h(gif.read_bytes())

    bench = tmp / "bench"
    _run(["maps", "benchmark", "mptd3-kT30-walls-simple", "planner", "--levels", "3", "--layouts", "2",
          "--episodes", "3", "--no-progress", "--out", str(bench)], ROOT)
    out["maps-benchmark/json"] = _json(bench / "benchmark.json")
    out["maps-benchmark/md"] = _h((bench / "benchmark.md").read_text())
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path)
    p.add_argument("--compare", nargs=2, type=Path, metavar=("BEFORE", "AFTER"))
    args = p.parse_args(argv)
    if args.compare:
        a, b = (json.loads(f.read_text()) for f in args.compare)
        differ = sorted(k for k in a.keys() | b.keys() if a.get(k) != b.get(k))
        for k in differ:
            print(f"DIFFERS  {k}: {a.get(k)} -> {b.get(k)}")
        print(f"{len(a.keys() | b.keys()) - len(differ)} same, {len(differ)} differ")
        return 1 if differ else 0
    fp = episodes()
    with tempfile.TemporaryDirectory() as tmp:
        fp.update(commands(Path(tmp)))
    text = json.dumps(fp, indent=1, sort_keys=True)
    if args.out:
        args.out.write_text(text + "\n")
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
