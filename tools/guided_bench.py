"""Is it the way or the flying? A shipped agent on the density suite, told the way to the evader.

In dense maps the learned agents time out in pockets and collide; the planner that knows the
map catches every time. Two explanations fit: the 9-ray policy does not know which way leads
out (it sees 15 units), or it knows but cannot fly it. This script separates them. It flies a
model on the layouts and episode seeds of a density-suite result (``uavsim maps benchmark``'s
``benchmark.json``) twice, in the same run: as it is, and *guided*, with the target entries of
its observation (evader x, y, bearing, distance, alpha) describing a waypoint on a planned path
to the evader instead of the evader itself. Everything else (rays, own state, the evader's
heading and speed, the env, the reward) is unchanged, and the policy is the shipped one, not
retrained. Where the guided flight catches and the plain one does not, knowing the way was
missing; where both fail, the flying is.

Guides (``--guide``):

- ``map``: the waypoint of ``uavsim.planner.PlannerPolicy``, which plans on the whole map: the
  most a guide can know. It routes through any gap the pursuer's disk fits, including gaps an
  agent may not be able to fly, so it is not a bound on what guidance buys.
- ``memory``: a grid of what this flight's own lidar has hit so far (each hit inflated by
  ``--inflate``; unseen cells count as free), replanned by Dijkstra every few steps or when a
  new hit lands: what an agent with a map of its own sensing could be told.

The waypoint is the evader when the straight line to it is clear (on the map or in memory);
else the farthest node along the path, ``lookahead`` nodes at most, on a clear line from the
pursuer. The distance entry is, with ``--distance path`` (the default), the path's length to the
evader (the straight distance when the line is clear), so a detour does not read as "nearly
there"; with ``--distance waypoint``, the straight distance to the waypoint.

    python tools/guided_bench.py --suite docs/results/density-validation/benchmark.json \\
        --model mptd3-kT30-walls-simple --guide map --out guided-map.json

Prints, per density, the capture rate plain and guided and what the failures were, with the
paired difference over layouts (mean and a 95 % t-interval), and writes it all to ``--out``.
Single-threaded; about 20 minutes for the 45 layouts at 50 episodes each.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from uavsim.geometry import wrap_pi  # noqa: E402
from uavsim.guide import MemoryGuide, MemoryMap  # noqa: E402,F401  (MemoryMap: the grid the memory guide plans on)
from uavsim.observation import ObservationLayout  # noqa: E402
from uavsim.params import GuideParams  # noqa: E402

GUIDES = ("map", "memory")


class GuidedObservation(gym.Wrapper):
    """The env with its observation's target entries describing a waypoint (module docstring)."""

    def __init__(self, env: gym.Env, guide: str = "map", *, cell: float = 2.0, inflate: float = 2.5,
                 replan_every: int = 5, lookahead: int = 20, distance: str = "path") -> None:
        if guide not in GUIDES:
            raise ValueError(f"--guide: one of {', '.join(GUIDES)}, got {guide!r}")
        super().__init__(env)
        sc = env.unwrapped.scenario
        self.guide = guide
        self.layout = ObservationLayout.for_scenario(sc)
        if distance not in ("path", "waypoint"):
            raise ValueError(f"--distance: path or waypoint, got {distance!r}")
        self.distance = distance
        if guide == "map":
            from uavsim.planner import PlannerPolicy

            self._planner = PlannerPolicy(sc)
        else:  # the env's own memory guide (uavsim.guide), applied here over a model trained without it
            self._memory = MemoryGuide(sc, GuideParams(cell=cell, inflate=inflate, replan_every=replan_every,
                                                       lookahead=lookahead))
            self.memory = self._memory.memory
        self.waypoint: tuple[float, float] | None = None

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        if self.guide == "map":
            self._planner.reset(self.env.unwrapped.obstacles)
        else:
            self._memory.reset()
        return self._guided(obs, info), info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        return self._guided(obs, info), reward, terminated, truncated, info

    def _map_waypoint(self, info) -> tuple[tuple[float, float], float]:
        px, py = float(info["pursuer"][0]), float(info["pursuer"][1])
        ex, ey = float(info["evader"][0]), float(info["evader"][1])
        w = self._planner.waypoint(info)
        if w == (ex, ey):
            return w, math.hypot(ex - px, ey - py)
        # the path's length: to the waypoint, then the planner's own path on from there
        space, pred = self._planner.space, self._planner._predecessors
        rest, node = 0.0, space.node(*w)
        for _ in range(100_000):
            if node < 0 or pred is None or pred[node] < 0:
                break
            nxt = int(pred[node])
            rest += math.dist(space.point(node), space.point(nxt))
            node = nxt
        return w, math.hypot(w[0] - px, w[1] - py) + rest

    def _memory_waypoint(self, obs, info) -> tuple[tuple[float, float], float]:
        g = self._memory.update(obs, info["pursuer"], info["evader"])
        return g.waypoint, g.path

    def _guided(self, obs: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        (wx, wy), path = self._map_waypoint(info) if self.guide == "map" else self._memory_waypoint(obs, info)
        self.waypoint = (wx, wy)
        px, py, _v, theta = (float(a) for a in info["pursuer"][:4])
        L = self.layout
        out = np.array(obs, dtype=np.float32, copy=True)
        beta = math.atan2(wy - py, wx - px)
        out[L.evader_xy] = (min(max(wx / L.width, 0.0), 1.0), min(max(wy / L.height, 0.0), 1.0))
        out[L.bearing] = beta / math.pi
        if self.distance == "waypoint":
            path = math.hypot(wx - px, wy - py)
        out[L.distance] = min(path / L.diagonal, 1.0)
        out[L.alpha] = wrap_pi(beta - theta) / math.pi
        return out


# ---------------------------------------------------------------------------- flying
def plot_failures(actor, make_env, seeds, circles, title: str, path: Path, most: int = 3) -> int:
    """The first ``most`` guided flights among ``seeds`` that do not catch, side by side: the
    pursuer's track (blue), the evader's (red), the waypoints it was told (green, every 5th
    step), the circles (grey). Returns how many it drew."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    env = make_env()
    fig, axes = plt.subplots(1, most, figsize=(5.2 * most, 5.4), squeeze=False)
    drawn = 0
    for seed in seeds:
        obs, info = env.reset(seed=int(seed))
        track, evader, told = [info["pursuer"][:2]], [info["evader"][:2]], []
        while True:
            obs, _r, terminated, truncated, info = env.step(actor(obs[None])[0])
            track.append(info["pursuer"][:2])
            evader.append(info["evader"][:2])
            told.append(env.waypoint)
            if terminated or truncated:
                break
        if info["outcome"] == "captured":
            continue
        ax = axes[0][drawn]
        for x, y, r in circles:
            ax.add_patch(plt.Circle((x, y), r, color="0.75", lw=0))
        track, evader, told = np.array(track), np.array(evader), np.array(told)
        ax.plot(told[::5, 0], told[::5, 1], ".", color="tab:green", ms=3, label="waypoint told")
        ax.plot(track[:, 0], track[:, 1], "-", color="tab:blue", lw=1.2, label="pursuer")
        ax.plot(evader[:, 0], evader[:, 1], "-", color="tab:red", lw=1.0, label="evader")
        ax.plot(*track[0], "o", color="tab:blue", ms=5)
        ax.plot(*evader[0], "o", color="tab:red", ms=5)
        w, h = env.unwrapped.scenario.arena.width, env.unwrapped.scenario.arena.height
        ax.set_xlim(0, w)
        ax.set_ylim(0, h)
        ax.set_aspect("equal")
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_title(f"episode seed {seed}: {info['outcome']} after {len(track) - 1} steps", fontsize=9)
        drawn += 1
        if drawn == most:
            break
    env.close()
    for ax in axes[0][drawn:]:
        ax.axis("off")
    if drawn:
        axes[0][0].legend(loc="lower right", fontsize=8)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return drawn


def fly(actor, make_env, seeds) -> dict[str, int]:
    """One episode per seed, one after another -> outcome counts."""
    env = make_env()
    counts: dict[str, int] = {}
    try:
        for seed in seeds:
            obs, info = env.reset(seed=int(seed))
            while True:
                obs, _r, terminated, truncated, info = env.step(actor(obs[None])[0])
                if terminated or truncated:
                    break
            counts[info["outcome"]] = counts.get(info["outcome"], 0) + 1
    finally:
        env.close()
    return counts


def paired(diffs: list[float]) -> tuple[float, float, float]:
    from uavsim.app.density.flying import t975

    d = np.asarray(diffs, float)
    if d.size < 2:
        return float(d.mean()), float(d.mean()), float(d.mean())
    half = t975(d.size - 1) * float(d.std(ddof=1)) / math.sqrt(d.size)
    return float(d.mean()), float(d.mean() - half), float(d.mean() + half)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--suite", type=Path, required=True, help="a uavsim maps benchmark result (benchmark.json): "
                   "its layouts and episode seeds are flown")
    p.add_argument("--model", default="mptd3-kT30-walls-simple", help="a shipped name or a policy file")
    p.add_argument("--guide", choices=GUIDES, default="map")
    p.add_argument("--episodes", type=int, default=None, help="episodes per layout (default: the suite result's)")
    p.add_argument("--counts", type=int, nargs="*", default=None, help="only these circle counts")
    p.add_argument("--inflate", type=float, default=2.5, help="memory guide: blocked radius around a hit")
    p.add_argument("--distance", choices=("path", "waypoint"), default="path",
                   help="the distance entry: the path's length to the evader, or the straight distance to the waypoint")
    p.add_argument("--figure", type=Path, default=None,
                   help="draw guided flights that failed (PNG) on --figure-map, then stop")
    p.add_argument("--figure-map", default=None, help="the suite map's name for --figure, e.g. density-n049-s20030")
    p.add_argument("--out", type=Path, default=None)
    a = p.parse_args(argv)
    if (a.out is None) == (a.figure is None):
        p.error("give --out (the benchmark) or --figure with --figure-map (a picture of failed flights)")
    if a.figure is not None and not a.figure_map:
        p.error("--figure needs --figure-map NAME (a map of the suite)")

    import functools

    from uavsim.app import envs
    from uavsim.app.density.flying import EPISODE_SEED, episode_seeds, resolve_flyer
    from uavsim.app.density.suite import SuiteSpec, layout_doc

    try:
        bench = json.loads(a.suite.read_text())
        suite = bench["suite"]
        spec = SuiteSpec(**suite["spec"])
        first = int(bench.get("arguments", {}).get("episode_seed") or EPISODE_SEED)
        episodes = a.episodes or int(bench["episodes"])
    except (OSError, ValueError, KeyError, TypeError) as exc:
        p.error(f"--suite {a.suite}: not a readable maps benchmark result ({exc})")
    try:
        flyer = resolve_flyer(a.model)
    except ValueError as exc:
        p.error(f"--model: {exc}")
    if flyer.policy is None:
        p.error("--model: a learned model (the guide rewrites its observation)")
    actor = flyer.make_policy(None)
    if a.figure is not None:
        for level in suite["levels"]:
            for lay in level["layouts"]:
                doc = layout_doc(lay["obstacles"], spec, level["count"], lay["seed"])
                if doc["name"] != a.figure_map:
                    continue
                choice = envs.EnvChoice(envs.DEFAULT_ENV, doc, doc["name"], dict(flyer.settings))
                title = (f"{a.model} told the way by the {a.guide} guide on {doc['name']} "
                         f"({100 * lay['density']:.1f} % covered)")
                n = plot_failures(actor, lambda: GuidedObservation(envs.make_env(choice), a.guide, inflate=a.inflate,
                                                                   distance=a.distance),
                                  episode_seeds(lay["slot"], episodes, first), lay["obstacles"], title, a.figure)
                print(f"{n} failed flights drawn: {a.figure}")
                return 0
        p.error(f"--figure-map: no map {a.figure_map!r} in {a.suite}")
    rows, t0 = [], time.time()
    for level in suite["levels"]:
        if a.counts is not None and level["count"] not in a.counts:
            continue
        for lay in level["layouts"]:
            doc = layout_doc(lay["obstacles"], spec, level["count"], lay["seed"])
            choice = envs.EnvChoice(envs.DEFAULT_ENV, doc, doc["name"], dict(flyer.settings))
            seeds = episode_seeds(lay["slot"], episodes, first)
            plain = fly(actor, functools.partial(envs.make_env, choice), seeds)
            guided = fly(actor, lambda: GuidedObservation(envs.make_env(choice), a.guide, inflate=a.inflate,
                                                                  distance=a.distance), seeds)
            rows.append({"count": level["count"], "slot": lay["slot"], "map": doc["name"], "density": lay["density"],
                         "episodes": episodes, "plain": plain, "guided": guided})
            print(f"{doc['name']}: plain {plain.get('captured', 0)}/{episodes}, guided {guided.get('captured', 0)}/{episodes} "
                  f"({time.time() - t0:.0f} s)", flush=True)
    def gain(r):  # the guided flight's capture rate minus the plain one's, on one layout
        return (r["guided"].get("captured", 0) - r["plain"].get("captured", 0)) / r["episodes"]

    summary = []
    for count in sorted({r["count"] for r in rows}):
        rs = [r for r in rows if r["count"] == count]
        line = {"count": count, "density": float(np.mean([r["density"] for r in rs])), "layouts": len(rs)}
        for side in ("plain", "guided"):
            for o in ("captured", "collision", "out_of_bounds", "timeout"):
                line[f"{side}_{o}"] = float(np.mean([r[side].get(o, 0) / r["episodes"] for r in rs]))
        line["paired"] = paired([gain(r) for r in rs])
        summary.append(line)
    total = paired([gain(r) for r in rows])
    print(f"\n{a.model}, guide {a.guide!r} (distance: {a.distance}), {episodes} episodes per layout (capture %; failures collision/exit/timeout %):")
    for s in summary:
        m, lo, hi = s["paired"]
        print(f"  {100 * s['density']:5.1f} % covered ({s['count']:2d} circles): plain {100 * s['plain_captured']:5.1f} "
              f"({100 * s['plain_collision']:.0f}/{100 * s['plain_out_of_bounds']:.0f}/{100 * s['plain_timeout']:.0f})"
              f"  guided {100 * s['guided_captured']:5.1f} ({100 * s['guided_collision']:.0f}/"
              f"{100 * s['guided_out_of_bounds']:.0f}/{100 * s['guided_timeout']:.0f})"
              f"  paired {100 * m:+.1f} ({100 * lo:+.1f} to {100 * hi:+.1f})")
    print(f"  all {len(rows)} layouts: paired {100 * total[0]:+.1f} ({100 * total[1]:+.1f} to {100 * total[2]:+.1f})")
    result = {"kind": "guided-bench", "model": a.model, "guide": a.guide, "distance": a.distance, "inflate": a.inflate,
              "suite": a.suite.as_posix() if not a.suite.is_absolute() else a.suite.name, "episodes": episodes,
              "first_episode_seed": first, "summary": summary, "paired_all": total, "layouts": rows,
              "wall_s": round(time.time() - t0, 1)}
    from agents.fileio import atomic_write_text

    a.out.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(a.out, json.dumps(result, indent=1) + "\n")
    print(f"written {a.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
