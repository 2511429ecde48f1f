"""Was a guided agent told a way it could fly when it failed? Its recorded failures, re-flown.

``uavsim maps benchmark`` records the episode seeds of every failed flight. This script flies the
failures of one model flown with the memory guide again (``tools/failed_flights.py``'s ``refly``:
the settings the benchmark flew it with) and, over the last ``--last`` steps of each (every 5th),
asks of the guide's waypoint:

- **clear**: the straight segment from the pursuer to its waypoint keeps ``--margin`` from every
  circle of the map (the true map, which the guide never sees): a way the pursuer could fly;
- **evader**: the waypoint is the evader itself (the guide saw no obstacle on the straight line);
- how far ahead the waypoint was (median), and whether the pursuer stayed in one spot (the
  whole last ``--last`` steps within ``--spot`` units of their mean: circling).

One row per density of the suite (from ``--min-circles`` up), written as JSON with ``--out``:

    python tools/told_way.py mptd3-kT30-walls-guided-dense \\
        --suite docs/results/density-validation/walls-guided-dense/benchmark.json \\
        --outcome timeout --most 4 --min-circles 39 --out told-way.json

Float rounding differs between CPU kinds, so a re-flown episode can end otherwise than the
result says; each row counts the flights that ended as recorded, and only those.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from failed_flights import read_suite_and_flyer, recorded_failures, refly, suite_layout  # noqa: E402


def segment_clearance(p: np.ndarray, w: np.ndarray, circles: np.ndarray) -> float:
    """The least distance from the segment p -> w to the surface of any circle (x, y, r) rows
    (negative inside one); inf for no circles."""
    if not len(circles):
        return float("inf")
    d = w - p
    length2 = float(d @ d)
    c = circles[:, :2]
    t = np.clip(((c - p) @ d) / length2, 0.0, 1.0) if length2 > 0 else np.zeros(len(c))
    nearest = p + t[:, None] * d
    return float((np.linalg.norm(nearest - c, axis=1) - circles[:, 2]).min())


def flight_marks(flight: dict, circles: np.ndarray, *, last: int, margin: float, spot: float) -> dict:
    """The last ``last`` steps of one re-flown flight (``refly``'s dict), every 5th step."""
    told = flight["told"]
    if not len(told):
        raise SystemExit("the model was not flown with the memory guide: no waypoints to judge")
    track, evader = flight["track"][1:], flight["evader"][1:]  # after step i, as told[i]
    steps = range(max(0, len(told) - last), len(told), 5)
    clear = [segment_clearance(track[i], told[i], circles) >= margin for i in steps]
    at_evader = [bool(np.allclose(told[i], evader[i])) for i in steps]
    ahead = [float(np.hypot(*(told[i] - track[i]))) for i in steps]
    tail = track[max(0, len(track) - last):]
    spread = float(np.linalg.norm(tail - tail.mean(0), axis=1).max())
    return {"seed": flight["seed"], "clear": float(np.mean(clear)), "evader": float(np.mean(at_evader)),
            "ahead": float(np.median(ahead)), "in_one_spot": spread <= spot}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("model", help="a shipped model name or a policy file flown with the memory guide")
    ap.add_argument("--suite", type=Path, required=True, help="a uavsim maps benchmark result (benchmark.json)")
    ap.add_argument("--outcome", choices=("timeout", "collision", "out_of_bounds"), default="timeout",
                    help="the failures to judge (default timeout)")
    ap.add_argument("--most", type=int, default=4, help="failed flights per layout (default 4)")
    ap.add_argument("--min-circles", type=int, default=0, help="densities from this many circles (default 0)")
    ap.add_argument("--last", type=int, default=100, help="steps judged at the end of each flight (default 100)")
    ap.add_argument("--margin", type=float, default=None,
                    help="clearance a way needs from every circle (default: the pursuer's radius)")
    ap.add_argument("--spot", type=float, default=8.0, help="'in one spot': within this of the mean (default 8)")
    ap.add_argument("--out", type=Path, default=None, help="also write the rows as JSON here")
    args = ap.parse_args(argv)
    for flag, value in (("--most", args.most), ("--last", args.last)):
        if value < 1:
            ap.error(f"{flag}: must be at least 1, got {value}")
    data, flyer = read_suite_and_flyer(ap, args.suite, args.model,
                                       "the planner flies without the memory guide: nothing to judge")
    rows = []
    for level in data["suite"]["levels"]:
        if level["count"] < args.min_circles:
            continue
        marks = []
        for layout in level["layouts"]:
            doc, _ = suite_layout(data, layout["name"])
            margin = float(doc.get("pursuer", {}).get("radius", 1.0)) if args.margin is None else args.margin
            circles = np.array([[c["x"], c["y"], c["radius"]] for c in doc["obstacles"]], float).reshape(-1, 3)
            failures = [f for f in recorded_failures(data, flyer.label, layout["name"])
                        if f["outcome"] == args.outcome][:args.most]
            for flight in refly(flyer, doc, [f["seed"] for f in failures]):
                if flight["outcome"] == args.outcome:
                    marks.append(flight_marks(flight, circles, last=args.last, margin=margin, spot=args.spot))
        if not marks:
            continue
        row = {"circles": level["count"], "flights": len(marks),
               "clear": float(np.mean([m["clear"] for m in marks])),
               "evader": float(np.mean([m["evader"] for m in marks])),
               "ahead_median": float(np.median([m["ahead"] for m in marks])),
               "in_one_spot": float(np.mean([m["in_one_spot"] for m in marks])), "per_flight": marks}
        rows.append(row)
        print(f"{row['circles']:3d} circles, {row['flights']:3d} {args.outcome}s: the way to the waypoint clear "
              f"{100 * row['clear']:5.1f} % of the judged steps (the evader itself {100 * row['evader']:4.1f} %), "
              f"median {row['ahead_median']:4.1f} units ahead; in one spot {100 * row['in_one_spot']:4.1f} % "
              "of the flights", flush=True)
    if args.out is not None:
        from agents.fileio import atomic_write_text

        doc = {"kind": "told-way", "model": flyer.label, "suite": str(args.suite), "outcome": args.outcome,
               "most": args.most, "last": args.last, "margin": args.margin, "spot": args.spot, "rows": rows}
        atomic_write_text(args.out, json.dumps(doc, indent=1) + "\n")
        print(f"written {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
