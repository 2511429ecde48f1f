"""Would braking save the collisions? A model flown on density-suite maps with a brake-ahead rule.

In dense maps a third of the shipped drawn-maps agent's flights collide. A rule in front of the
policy answers whether braking would turn those into captures: whenever one of the ``--rays``
rays nearest the heading reads less than ``--brake`` units, the speed command is replaced by full
braking (the turn is the policy's). The model is flown with the settings the benchmark flew it
with, on the layouts and episode seeds of a ``uavsim maps benchmark`` result, once per brake
distance (0: no rule), so every row is paired with the others episode by episode.

    python tools/brake_ahead.py mptd3-kT30-walls-guided-dense \\
        --suite docs/results/density-validation/walls-guided-dense/benchmark.json \\
        --counts 49 68 --episodes 10 --brake 0 3 5 --out brake-ahead.json

Prints, per circle count and brake distance, the outcomes over the layouts' episodes.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

OUTCOMES = ("captured", "collision", "out_of_bounds", "timeout")


def forward_rays(scenario, n: int) -> np.ndarray:
    """Observation indices of the ``n`` rays nearest the heading."""
    from uavsim.lidar import ray_offsets
    from uavsim.observation import ObservationLayout

    layout = ObservationLayout.for_scenario(scenario)
    rays = np.arange(layout.rays.start, layout.rays.stop)
    offsets = np.asarray(ray_offsets(scenario.lidar), dtype=float)
    nearest = np.argsort(np.abs((offsets + np.pi) % (2 * np.pi) - np.pi), kind="stable")
    return rays[nearest[:n]]


def fly(flyer, doc, seeds, brake: float, n_rays: int) -> dict[str, int]:
    from guided_bench import fly as fly_seeds
    from uavsim.app import envs

    env = envs.make_env(envs.EnvChoice(envs.DEFAULT_ENV, doc, doc["name"], dict(flyer.settings)))
    scenario = env.unwrapped.scenario
    policy = flyer.make_policy(scenario)
    ahead, reach = forward_rays(scenario, n_rays), float(scenario.lidar.range)

    def braked(obs: np.ndarray) -> np.ndarray:  # a batch of one, as fly_seeds hands it
        action = np.array(policy(obs), dtype=np.float32)
        if brake > 0 and float(obs[0, ahead].min()) * reach < brake:
            action[0, 1] = -1.0
        return action

    return {**dict.fromkeys(OUTCOMES, 0), **fly_seeds(braked, lambda: env, seeds)}  # it closes env


def main(argv: list[str] | None = None) -> int:
    from failed_flights import suite_layout
    from uavsim.app.density.flying import EPISODE_SEED, episode_seeds, resolve_flyer

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("model", help="a shipped model name or a policy file")
    ap.add_argument("--suite", type=Path, required=True, help="a uavsim maps benchmark result (benchmark.json)")
    ap.add_argument("--counts", type=int, nargs="+", required=True, help="circle counts (densities) to fly")
    ap.add_argument("--episodes", type=int, default=10, help="episodes per layout (default 10)")
    ap.add_argument("--brake", type=float, nargs="+", default=[0.0, 3.0, 5.0],
                    help="brake distances in units (0: no rule; default 0 3 5)")
    ap.add_argument("--rays", type=int, default=3, help="how many rays nearest the heading the rule reads (default 3)")
    ap.add_argument("--out", type=Path, default=None, help="write the counts as JSON here")
    args = ap.parse_args(argv)
    if args.episodes < 1 or args.rays < 1 or any(b < 0 for b in args.brake):
        ap.error("--episodes and --rays must be at least 1, --brake distances at least 0")
    data = json.loads(args.suite.read_text())
    first = data.get("arguments", {}).get("episode_seed") or EPISODE_SEED
    try:
        flyer = resolve_flyer(args.model)
    except ValueError as exc:
        ap.error(str(exc))
    levels = [lv for lv in data["suite"]["levels"] if lv["count"] in args.counts]
    if not levels:
        ap.error(f"--counts: none of {args.counts} in the suite (its counts: "
                 f"{', '.join(str(lv['count']) for lv in data['suite']['levels'])})")
    rows = []
    for level in levels:
        for brake in args.brake:
            total = dict.fromkeys(OUTCOMES, 0)
            for layout in level["layouts"]:
                doc, _ = suite_layout(data, layout["name"])
                got = fly(flyer, doc, episode_seeds(layout["slot"], args.episodes, first), brake, args.rays)
                for k, v in got.items():
                    total[k] = total.get(k, 0) + v
            n = sum(total.values())
            rows.append({"count": level["count"], "brake": brake, "episodes": n, **total})
            print(f"{level['count']:3d} circles, brake {brake:g}: " + ", ".join(
                f"{k} {100 * total[k] / n:.0f} %" for k in OUTCOMES) + f" ({n} episodes)", flush=True)
    if args.out:
        tmp = args.out.with_name(args.out.name + ".tmp")
        tmp.write_text(json.dumps({"model": flyer.label, "suite": args.suite.as_posix(), "episode_seed": first,
                                   "episodes_per_layout": args.episodes, "rays": args.rays, "rows": rows}, indent=1))
        tmp.replace(args.out)
        print(f"written {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
