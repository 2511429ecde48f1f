"""An arm's seeds on a density suite against a reference agent: the claim the suite can carry.

``uavsim maps benchmark`` compares models one by one, paired over layouts. An arm is several
seeds of one recipe, and a claim about the arm needs all of them. This script reads one or more
``benchmark.json`` files of the same suite (same maps, episodes and episode seeds), takes the
models named for each arm, and prints, for all layouts, those up to 30 % covered and those above:

- each seed's mean capture and its paired difference from the reference (mean over layouts, 95 %
  paired bootstrap interval over layouts, as ``maps benchmark`` computes it);
- the arm's mean and IQM over seeds x layouts with rliable's 95 % stratified-bootstrap
  intervals, beside the reference's (Agarwal et al. 2021; the bootstrap resamples runs within
  each layout, so a single run, like a shipped reference, has no interval);
- the paired difference of the arm's seed-mean, layout by layout, from the reference, with its
  95 % paired bootstrap interval: the arm beats the reference when that interval lies above 0.

The reference may be an arm too (``--reference NAME=MODEL,MODEL,...``): its seed-mean per layout
is what the others are paired with, and its own intervals come from its seeds. That compares two
recipes, each over its seeds, on the same layouts.

    python tools/density_seeds.py runs/finetune/validation/benchmark.json \\
        --reference mptd3-kT30-walls-simple \\
        --arm guided=walls-family-dense-guided-s0,walls-family-dense-guided-s1,walls-family-dense-guided-s2 \\
        --out runs/finetune/validation/arms.json

Needs the ``sweep`` extra (rliable).
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from agents.fileio import atomic_write_text  # noqa: E402
from uavsim.app.density.flying import layout_rate  # noqa: E402
from uavsim.app.plots.density import DENSE, PAIRED_RESAMPLES  # noqa: E402

PARTS = (("all", lambda d: True), (f"<= {100 * DENSE:.0f} %", lambda d: d <= DENSE),
         (f"> {100 * DENSE:.0f} %", lambda d: d > DENSE))


def read_results(paths: list[Path]) -> dict[str, dict[tuple[int, int], dict]]:
    """model -> (level, slot) -> its result row, from every file; the files must fly the same suite."""
    by: dict[str, dict[tuple[int, int], dict]] = {}
    suite = None
    for path in paths:
        try:
            data = json.loads(path.read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise SystemExit(f"{path}: cannot read a benchmark result ({exc})") from None
        if not isinstance(data, dict) or not isinstance(data.get("results"), list):
            raise SystemExit(f"{path}: not a uavsim maps benchmark result (no 'results')")
        here = (json.dumps(data.get("suite"), sort_keys=True), data.get("episodes"), data.get("episode_seeding"))
        if suite is not None and here != suite:
            raise SystemExit(f"{path}: another suite, episode count or episode seeding than {paths[0]}; "
                             "compare results of one suite only")
        suite = here
        for row in data["results"]:
            by.setdefault(row["model"], {})[(int(row["level"]), int(row["slot"]))] = row
    return by


def paired(diff: np.ndarray, rng: np.random.Generator) -> tuple[float, float, float]:
    boot = diff[rng.integers(0, diff.size, (PAIRED_RESAMPLES, diff.size))].mean(axis=1)
    return float(diff.mean()), float(np.percentile(boot, 2.5)), float(np.percentile(boot, 97.5))


def compare(by, reference: str, arms: dict[str, list[str]], rate: str = "success", seed: int = 0,
            reference_models: list[str] | None = None) -> dict:
    """``reference``: a model label, or with ``reference_models`` an arm's name and its seeds'."""
    from uavsim.app.stats.intervals import interval_estimates

    ref_models = list(reference_models) if reference_models else [reference]
    for name in [*ref_models, *(m for ms in arms.values() for m in ms)]:
        if name not in by:
            raise SystemExit(f"model {name!r} is not in the results; models there: {', '.join(sorted(by))}")
    out: dict = {"reference": reference, "rate": rate, "arms": {a: list(ms) for a, ms in arms.items()}, "parts": []}
    if reference_models:
        out["reference_models"] = ref_models
    for part, keep in PARTS:
        keys = sorted(k for k, row in by[ref_models[0]].items() if keep(float(row["density"])))
        missing = [m for m in ref_models if any(k not in by[m] for k in keys)]
        if missing:
            raise SystemExit(f"--reference {reference}: {', '.join(missing)} not flown on every layout of {ref_models[0]}")
        for arm, models in arms.items():
            missing = [m for m in models if any(k not in by[m] for k in keys)]
            if missing:
                raise SystemExit(f"--arm {arm}: {', '.join(missing)} not flown on every layout of the reference")
        if not keys:
            continue
        ref_mat = np.array([[layout_rate(by[m][k], rate) for k in keys] for m in ref_models])
        ref = ref_mat.mean(axis=0)
        scores = {reference: ref_mat}
        entry: dict = {"part": part, "layouts": len(keys), "reference_mean": float(ref.mean()), "arms": {}}
        rng = np.random.default_rng(seed)
        for arm, models in arms.items():
            mat = np.array([[layout_rate(by[m][k], rate) for k in keys] for m in models])
            scores[arm] = mat
            seeds = []
            for m, row in zip(models, mat):
                d, lo, hi = paired(row - ref, rng)
                seeds.append({"model": m, "mean": float(row.mean()), "diff": d, "lo": lo, "hi": hi,
                              "better": int((row > ref).sum()), "worse": int((row < ref).sum())})
            d, lo, hi = paired(mat.mean(axis=0) - ref, rng)
            entry["arms"][arm] = {"seeds": seeds, "paired_seed_mean": {"diff": d, "lo": lo, "hi": hi}}
        est = interval_estimates(scores, seed=seed)
        for arm in scores:
            target = entry if arm == reference else entry["arms"][arm]
            target["rliable" if arm != reference else "reference_rliable"] = {k: v.to_dict() for k, v in est[arm].items()}
        out["parts"].append(entry)
    return out


def lines(result: dict) -> list[str]:
    ref = result["reference"]
    text = [f"capture against {ref}, percentage points; 95 % intervals (paired: bootstrap over layouts; "
            "mean / IQM: rliable stratified bootstrap over seeds x layouts)"]
    for part in result["parts"]:
        rr = part["reference_rliable"]["mean"]
        text.append(f"\n{part['part']} ({part['layouts']} layouts): {ref} {100 * part['reference_mean']:.1f} "
                    f"[{100 * rr['low']:.1f}, {100 * rr['high']:.1f}]")
        for arm, a in part["arms"].items():
            for s in a["seeds"]:
                text.append(f"  {arm} {s['model']}: {100 * s['mean']:.1f}, paired {100 * s['diff']:+.1f} "
                            f"({100 * s['lo']:+.1f} to {100 * s['hi']:+.1f}), better on {s['better']}, worse on {s['worse']}")
            m, q, p = a["rliable"]["mean"], a["rliable"]["iqm"], a["paired_seed_mean"]
            text.append(f"  {arm} ({len(a['seeds'])} seeds): mean {100 * m['point']:.1f} [{100 * m['low']:.1f}, "
                        f"{100 * m['high']:.1f}], IQM {100 * q['point']:.1f} [{100 * q['low']:.1f}, {100 * q['high']:.1f}]; "
                        f"seed-mean paired {100 * p['diff']:+.1f} ({100 * p['lo']:+.1f} to {100 * p['hi']:+.1f})")
    return text


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("benchmarks", nargs="+", type=Path, help="benchmark.json files of one suite")
    ap.add_argument("--reference", required=True, metavar="MODEL | NAME=MODEL,MODEL,...",
                    help="the model to compare against, e.g. mptd3-kT30-walls-simple, or an arm (its seed mean)")
    ap.add_argument("--arm", action="append", required=True, metavar="NAME=MODEL,MODEL,...",
                    help="an arm and its seeds' model labels as the benchmark names them")
    ap.add_argument("--rate", choices=("success", "tracking"), default="success")
    ap.add_argument("--out", type=Path, help="write the figures as JSON here")
    args = ap.parse_args(argv)
    arms = {}
    for spec in args.arm:
        name, sep, models = spec.partition("=")
        if not sep or not name or not models:
            ap.error(f"--arm {spec!r}: give NAME=MODEL,MODEL,...")
        arms[name] = [m for m in models.split(",") if m]
    reference, sep, ref_models = args.reference.partition("=")
    if sep and (not reference or not ref_models.strip(",")):
        ap.error(f"--reference {args.reference!r}: give MODEL or NAME=MODEL,MODEL,...")
    result = compare(read_results(args.benchmarks), reference, arms, rate=args.rate,
                     reference_models=[m for m in ref_models.split(",") if m] if sep else None)
    print("\n".join(lines(result)))
    if args.out:
        atomic_write_text(args.out, json.dumps(result, indent=2) + "\n")
        print(f"written {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
