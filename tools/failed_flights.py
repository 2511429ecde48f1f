"""The failed flights of one model on one map of a density-suite result, drawn side by side.

``uavsim maps benchmark`` records, for every model and layout, the seeds of the episodes that did
not end captured. This script flies those episodes again, with the settings the benchmark flew the
model with (its training map's lidar and reward, the guide it is shipped with), and draws them:
the pursuer's track (blue), the evader's (red), the guide's waypoints when it flies with one
(purple, every 5th step), the circles (grey), each panel titled with how the episode ended.

    python tools/failed_flights.py mptd3-kT30-walls-guided-dense \\
        --suite docs/results/density-validation/walls-guided-dense/benchmark.json \\
        --map density-n049-s20030 --most 3 --outcome timeout --out failures.png

A re-flown episode that ends otherwise than the result says is reported (float rounding differs
between CPU kinds, so a seeded episode can end differently on another machine); it is drawn as it
ended here.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def suite_layout(data: dict[str, Any], name: str) -> tuple[dict[str, Any], dict[str, Any]]:
    """(the layout's scenario dict, as the benchmark built it; the layout's entry) for map ``name``."""
    from uavsim.app.density.suite import SuiteSpec, layout_doc

    spec = SuiteSpec(**data["suite"]["spec"])
    for level in data["suite"]["levels"]:
        for layout in level["layouts"]:
            if layout["name"] == name:
                return layout_doc(layout["obstacles"], spec, level["count"], layout["seed"]), layout
    names = [lay["name"] for lv in data["suite"]["levels"] for lay in lv["layouts"]]
    raise SystemExit(f"--map: no layout {name!r} in the suite (its maps: {names[0]} ... {names[-1]})")


def recorded_failures(data: dict[str, Any], label: str, name: str) -> list[dict[str, Any]]:
    rows = [r for r in data["results"] if r["model"] == label and r["map"] == name]
    if not rows:
        models = sorted({r["model"] for r in data["results"]})
        raise SystemExit(f"{label}: not in the result (its models: {', '.join(models)})")
    return rows[0]["failures"]


def refly(flyer, doc: dict[str, Any], seeds: list[int]) -> list[dict[str, Any]]:
    """Each seed's episode with ``flyer`` on the map ``doc``: outcome, steps, the tracks and waypoints."""
    from uavsim.app import envs

    env = envs.make_env(envs.EnvChoice(envs.DEFAULT_ENV, doc, doc["name"], dict(flyer.settings)))
    policy = flyer.make_policy(env.unwrapped.scenario)
    flights = []
    try:
        for seed in seeds:
            obs, info = env.reset(seed=int(seed))
            track, evader, told = [info["pursuer"][:2]], [info["evader"][:2]], []
            while True:
                obs, _r, terminated, truncated, info = env.step(policy(obs[None])[0])
                track.append(info["pursuer"][:2])
                evader.append(info["evader"][:2])
                if info.get("guide"):
                    told.append(info["guide"]["waypoint"])
                if terminated or truncated:
                    break
            flights.append({"seed": int(seed), "outcome": info["outcome"], "steps": len(track) - 1,
                            "track": np.array(track), "evader": np.array(evader), "told": np.array(told)})
    finally:
        env.close()
    return flights


def draw(flights: list[dict[str, Any]], doc: dict[str, Any], title: str, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = max(1, len(flights))
    fig, axes = plt.subplots(1, n, figsize=(5.2 * n, 5.6), squeeze=False)
    w, h = doc["arena"]["width"], doc["arena"]["height"]
    for ax, f in zip(axes[0], flights):
        for c in doc["obstacles"]:
            ax.add_patch(plt.Circle((c["x"], c["y"]), c["radius"], color="0.75", lw=0))
        if len(f["told"]):
            ax.plot(f["told"][::5, 0], f["told"][::5, 1], "D", color="tab:purple", ms=2.5, label="waypoint (guide)")
        ax.plot(f["track"][:, 0], f["track"][:, 1], "-", color="tab:blue", lw=1.2, label="pursuer")
        ax.plot(f["evader"][:, 0], f["evader"][:, 1], "-", color="tab:red", lw=1.0, label="evader")
        ax.plot(*f["track"][0], "o", color="tab:blue", ms=5)
        ax.plot(*f["evader"][0], "o", color="tab:red", ms=5)
        ax.plot(*f["track"][-1], "x", color="tab:blue", ms=7)
        ax.set_xlim(0, w)
        ax.set_ylim(0, h)
        ax.set_aspect("equal")
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_title(f"episode seed {f['seed']}: {f['outcome']} after {f['steps']} steps", fontsize=9)
    if not flights:
        axes[0][0].axis("off")
        axes[0][0].text(0.5, 0.5, "no failed flights", ha="center", va="center")
    else:
        axes[0][0].legend(loc="lower right", fontsize=8)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp.png")
    fig.savefig(tmp, dpi=80)
    plt.close(fig)
    tmp.replace(path)


def read_suite_and_flyer(ap: argparse.ArgumentParser, suite: Path, model: str, planner_note: str):
    """(the benchmark result at ``suite``, the flyer of ``model``), or ``ap.error`` naming the flag
    that is wrong; ``planner_note`` is the error for the planner, which flies without observations."""
    from uavsim.app.density.flying import resolve_flyer

    try:
        data = json.loads(suite.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        ap.error(f"--suite {suite}: {exc}")
    if data.get("kind") != "uavsim maps benchmark":
        ap.error(f"--suite {suite}: not a uavsim maps benchmark result")
    try:
        flyer = resolve_flyer(model)
    except ValueError as exc:
        ap.error(str(exc))
    if flyer.knows_map:
        ap.error(planner_note)
    return data, flyer


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("model", help="a shipped model name or a policy file, as the result names it")
    ap.add_argument("--suite", type=Path, required=True, help="a uavsim maps benchmark result (benchmark.json)")
    ap.add_argument("--map", required=True, help="the layout's name, e.g. density-n049-s20030")
    ap.add_argument("--most", type=int, default=3, help="how many failed flights to draw (default 3)")
    ap.add_argument("--outcome", choices=("timeout", "collision", "out_of_bounds"), default=None,
                    help="only the failures that ended so (default: all)")
    ap.add_argument("--out", type=Path, required=True, help="the figure (.png)")
    args = ap.parse_args(argv)
    if args.most < 1:
        ap.error(f"--most: must be at least 1, got {args.most}")
    data, flyer = read_suite_and_flyer(
        ap, args.suite, args.model, "the planner is flown from the env's state, not an observation: record its "
        "flights with uavsim record --policy planner")
    doc, layout = suite_layout(data, args.map)
    failures = [f for f in recorded_failures(data, flyer.label, args.map)
                if args.outcome is None or f["outcome"] == args.outcome][:args.most]
    flights = refly(flyer, doc, [f["seed"] for f in failures])
    for want, got in zip(failures, flights):
        line = f"seed {got['seed']}: {got['outcome']} after {got['steps']} steps"
        if got["outcome"] != want["outcome"]:
            line += f" (the result says {want['outcome']}: flown on another CPU kind?)"
        print(line)
    covered = 100 * layout["density"]
    draw(flights, doc, f"{flyer.label} on {args.map} ({len(doc['obstacles'])} circles, {covered:.1f} % covered): "
                       f"{len(flights)} of its failed flights", args.out)
    print(f"written {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
