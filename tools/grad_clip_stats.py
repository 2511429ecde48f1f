"""How much gradient clipping at g_clip touches a trained agent's gradients.

For each training checkpoint: fly its policy with exploration noise for --transitions env
steps on the map it trained on, then, for --batches batches of --batch-size transitions drawn
uniformly from those, compute the critic's gradient (both critics, the loss of Algorithm 1
step 7, target from the checkpoint's target networks) and the actor's (step 9), exactly as the
update does but without stepping the optimizers, and report

- the total L2 norm over the parameters (what norm clipping compares with g_clip) and the
  fraction of batches whose norm exceeds g_clip (norm clipping shrinks those by g_clip / norm);
- the fraction of gradient entries with |g| > g_clip (what value clipping changes).

    python tools/grad_clip_stats.py runs/sweeps/study/mptd3-value-s0 runs/sweeps/study/mptd3-norm-s0 \
        [--transitions 4000 --batches 200 --clip 0.5 --seed 0 --out grad-clip.json]

The transitions are stored as the env ends them (a timeout bootstraps); for a timeout_mode
"fail" agent this differs from what it trained on at the few timeout steps.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))


def _checkpoint(path: Path) -> Path:
    return path / "checkpoint.pt" if path.is_dir() else path


def collect(agent, run: dict, transitions: int, seed: int):
    """(o, a in [-1, 1], r, o', terminated) arrays from flying ``agent`` with exploration noise."""
    from uavsim.app import envs

    env = envs.make_env(envs.choose_env(trained=run))  # the map (and settings) it trained on
    obs_l, act_l, rew_l, next_l, term_l = [], [], [], [], []
    obs, _ = env.reset(seed=seed)
    episode = 0
    while len(obs_l) < transitions:
        action = agent.act(obs, explore=True)
        nxt, reward, terminated, truncated, _ = env.step(action)
        obs_l.append(obs)
        act_l.append(agent.normalize_action(action))
        rew_l.append(reward)
        next_l.append(nxt)
        term_l.append(float(terminated))
        obs = nxt
        if terminated or truncated:
            episode += 1
            obs, _ = env.reset(seed=seed + episode)
    env.close()
    return [np.asarray(x, np.float32) for x in (obs_l, act_l, rew_l, next_l, term_l)]


def measure(path: Path, transitions: int, batches: int, batch_size: int, clip: float, seed: int) -> dict:
    import torch

    from agents.buffers import Batch
    from agents.checkpoint import load_checkpoint

    agent, data = load_checkpoint(_checkpoint(path), load_replay=False)
    arrays = collect(agent, data.get("run") or {}, transitions, seed)
    rng = np.random.default_rng(seed)
    rows = {"critic": [], "actor": []}
    for _ in range(batches):
        idx = rng.integers(0, len(arrays[0]), batch_size)
        batch = Batch(*(torch.from_numpy(a[idx]) for a in arrays))
        y = agent.target(batch)
        q = agent.critic(batch.observations, batch.actions).float()
        critic_loss = (q - y).pow(2).mean(dim=1).sum()
        actor_loss = -agent.critic.q1(batch.observations, agent.actor(batch.observations)).float().mean()
        for name, loss, params in (("critic", critic_loss, agent.critic_params),
                                   ("actor", actor_loss, agent.actor_params)):
            grads = torch.autograd.grad(loss, params)
            flat = torch.cat([g.reshape(-1) for g in grads])
            rows[name].append((float(flat.norm()), float((flat.abs() > clip).float().mean())))
    out = {"checkpoint": str(_checkpoint(path)), "algo": data["algo"],
           "grad_clip_mode": data["config"].get("grad_clip_mode"), "grad_clip": data["config"].get("grad_clip"),
           "transitions": transitions, "batches": batches, "batch_size": batch_size, "clip": clip}
    for name, values in rows.items():
        norms = np.array([v[0] for v in values])
        entries = np.array([v[1] for v in values])
        out[name] = {"norm_median": float(np.median(norms)), "norm_p10": float(np.percentile(norms, 10)),
                     "norm_p90": float(np.percentile(norms, 90)),
                     "batches_over_clip": float((norms > clip).mean()),
                     "norm_clip_factor_median": float(np.median(np.minimum(1.0, clip / norms))),
                     "entries_over_clip": float(entries.mean())}
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("runs", nargs="+", type=Path, help="run folders or checkpoint.pt files")
    ap.add_argument("--transitions", type=int, default=4000)
    ap.add_argument("--batches", type=int, default=200)
    ap.add_argument("--batch-size", type=int, default=256)
    ap.add_argument("--clip", type=float, default=0.5, help="g_clip (Table 1: 0.5)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, help="write the figures as JSON here")
    args = ap.parse_args(argv)
    import torch

    torch.set_num_threads(1)
    results = []
    print(f"{'run':40s} {'net':6s} {'norm median [p10, p90]':>24s} {'batches > clip':>14s} "
          f"{'norm-clip factor':>16s} {'entries > clip':>14s}")
    for path in args.runs:
        if not _checkpoint(path).exists():
            ap.error(f"{path}: no checkpoint.pt")
        r = measure(path, args.transitions, args.batches, args.batch_size, args.clip, args.seed)
        results.append(r)
        for name in ("critic", "actor"):
            m = r[name]
            print(f"{str(path)[-40:]:40s} {name:6s} {m['norm_median']:8.3f} [{m['norm_p10']:.3f}, {m['norm_p90']:.3f}] "
                  f"{100 * m['batches_over_clip']:13.1f}% {m['norm_clip_factor_median']:16.3f} "
                  f"{m['entries_over_clip']:14.2e}")
    if args.out:
        from agents.fileio import atomic_write_json

        atomic_write_json(args.out, results)
    return 0


if __name__ == "__main__":
    sys.exit(main())
