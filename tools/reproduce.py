"""Reproduce the MPTD3 paper's experiments (Sec. 5) and write docs/RESULTS.md.

The paper's protocol, with its hyperparameters (Table 1, the defaults of agents.config):

* train TD3 and MPTD3 on the simple map without noise, and MPTD3 on the simple map with
  lidar noise (Sec. 5.1, 5.2), 2000 episodes each;
* evaluate each deterministic policy for 1000 episodes on the simple and on the complex map
  (Sec. 5.3: no retraining), with and without noise;
* report success rates beside the paper's, training curves, GIFs of tracking flights, and
  env steps / wall-clock time to reach 90 % and 95 % training success.

It runs in parts, one training run per invocation, and every part resumes or skips what is
done, so an interrupted reproduction continues where it stopped::

    python tools/reproduce.py train mptd3          # or td3, mptd3-noise; resumes if interrupted
    python tools/reproduce.py evaluate             # 1000 episodes x {simple, complex} x {noise, none}
    python tools/reproduce.py export               # actors + model cards -> models/
    python tools/reproduce.py report               # docs/RESULTS.md, curves, GIFs
    python tools/reproduce.py all                  # everything above, in order
    python tools/reproduce.py status               # what is done

Runs live in runs/repro/NAME (one uavsim train run directory each).
"""
from __future__ import annotations

import argparse
import csv
import json
import os
import platform
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
RUNS = ROOT / "runs" / "repro"
RESULTS = ROOT / "docs" / "results"
MODELS = ROOT / "models"
EVAL_SEED = 12345
"""Seed of the first evaluation episode: disjoint from the training seeds (0...)."""

# name -> (algo, noise during training)
EXPERIMENTS: dict[str, tuple[str, bool]] = {
    "td3": ("td3", False),
    "mptd3": ("mptd3", False),
    "mptd3-noise": ("mptd3", True),
}
GIF_EPISODES = 3
"""Consecutive episodes per GIF, as they come (no picking of seeds or outcomes)."""
EVAL_GRID = [(scenario, noise) for scenario in ("simple", "complex") for noise in (False, True)]

# The paper's reported test success rates (SPEC.md, last section); None = not reported.
PAPER = {
    ("td3", "simple", False): "> 97 %",
    ("mptd3", "simple", False): "> 99 %",
    ("mptd3-noise", "simple", True): "99.8 %",
    ("td3", "complex", False): "> 94 %",
    ("mptd3", "complex", False): "> 98 %",
    ("mptd3-noise", "complex", True): "> 98 %",
}


def _cli(argv: list[str]) -> int:
    from uavsim.cli import main

    print("$ uavsim " + " ".join(argv), flush=True)
    return main(argv)


def run_dir(name: str, seed: int) -> Path:
    return RUNS / f"{name}-s{seed}"


def train(name: str, episodes: int, seed: int, threads: int, progress: bool) -> int:
    algo, noise = EXPERIMENTS[name]
    out = run_dir(name, seed)
    common = ["--threads", str(threads)] + ([] if progress else ["--no-progress"])
    if (out / "checkpoint.pt").exists():
        done = _episodes_done(out)
        if done >= episodes:
            print(f"{out}: already trained ({done} episodes)")
            return 0
        return _cli(["train", "--resume", str(out), "--episodes", str(episodes)] + common)
    argv = ["train", "--algo", algo, "--scenario", "simple", "--episodes", str(episodes), "--seed", str(seed),
            "--out", str(out)] + common
    if noise:
        argv.append("--noise")
    return _cli(argv)


def _episodes_done(out: Path) -> int:
    metrics = out / "metrics.csv"
    if not metrics.exists():
        return 0
    with metrics.open() as f:
        return sum(1 for _ in csv.DictReader(f))


def _eval_path(name: str, seed: int, scenario: str, noise: bool) -> Path:
    return RESULTS / f"eval-{name}-s{seed}-{scenario}{'-noise' if noise else ''}.json"


def evaluate(names: list[str], seed: int, episodes: int, threads: int, force: bool) -> int:
    RESULTS.mkdir(parents=True, exist_ok=True)
    for name in names:
        ckpt = run_dir(name, seed) / "checkpoint.pt"
        if not ckpt.exists():
            print(f"{name}: not trained yet ({ckpt} missing), skipped")
            continue
        for scenario, noise in EVAL_GRID:
            out = _eval_path(name, seed, scenario, noise)
            if out.exists() and not force and json.loads(out.read_text()).get("episodes") == episodes:
                continue
            argv = ["evaluate", str(ckpt), "--scenario", scenario, "--episodes", str(episodes),
                    "--seed", str(EVAL_SEED), "--out", str(out), "--threads", str(threads)]
            t0 = time.perf_counter()
            rc = _cli(argv + (["--noise"] if noise else ["--no-noise"]))  # explicit: the default is "as trained"
            if rc:
                return rc
            data = json.loads(out.read_text())
            data.setdefault("meta", {})["wall_clock_s"] = round(time.perf_counter() - t0, 1)
            data["meta"]["trained_episodes"] = _episodes_done(run_dir(name, seed))
            out.write_text(json.dumps(data, indent=2) + "\n")
    return 0


def _milestones(metrics: Path, levels=(0.90, 0.95)) -> dict[float, dict | None]:
    """First episode at which the moving (last-100) training success rate reached each level."""
    found: dict[float, dict | None] = {lv: None for lv in levels}
    with metrics.open() as f:
        for row in csv.DictReader(f):
            ep, rate = int(row["episode"]), float(row["success_rate"])
            for lv in levels:
                if found[lv] is None and ep >= 100 and rate >= lv:
                    found[lv] = {"episode": ep, "total_steps": int(row["total_steps"]),
                                 "wall_time_s": float(row["wall_time"])}
    return found


PHASE = 250
"""Episodes per block in the training-phase table of RESULTS.md."""


def _phases(metrics: Path) -> list[dict]:
    """Outcome counts and the mean length of captured episodes per block of PHASE episodes."""
    rows = list(csv.DictReader(metrics.open()))
    blocks = []
    for lo in range(0, len(rows), PHASE):
        block = rows[lo:lo + PHASE]
        caps = [int(r["steps"]) for r in block if r["outcome"] == "captured"]
        count = {o: sum(r["outcome"] == o for r in block) for o in ("timeout", "out_of_bounds", "collision")}
        blocks.append({"first": lo + 1, "last": lo + len(block), "success": len(caps) / len(block),
                       "capture_steps": sum(caps) / len(caps) if caps else float("nan"), **count})
    return blocks


def _training_summary(out: Path) -> dict:
    metrics = out / "metrics.csv"
    rows = list(csv.DictReader(metrics.open()))
    last = rows[-1] if rows else {}
    return {
        "episodes": len(rows),
        "total_steps": int(last.get("total_steps", 0) or 0),
        "wall_time_s": float(last.get("wall_time", 0) or 0),
        "final_success_rate": float(last.get("success_rate", 0) or 0),
        "milestones": {f"{int(k * 100)}%": v for k, v in _milestones(metrics).items()},
    }


def export(names: list[str], seed: int) -> int:
    import agents

    for name in names:
        out = run_dir(name, seed)
        ckpt = out / "checkpoint.pt"
        if not ckpt.exists():
            print(f"{name}: not trained yet, skipped")
            continue
        dest = MODELS / f"{name}-simple"
        dest.mkdir(parents=True, exist_ok=True)
        agents.export_actor(ckpt, dest / "actor.pt")
        config = json.loads((out / "config.json").read_text())
        summary = _training_summary(out)
        evals = {}
        for scenario, noise in EVAL_GRID:
            p = _eval_path(name, seed, scenario, noise)
            if p.exists():
                evals[f"{scenario}{' + noise' if noise else ''}"] = json.loads(p.read_text())
        (dest / "MODEL_CARD.md").write_text(_model_card(name, seed, config, summary, evals))
        print(f"exported {dest / 'actor.pt'} and MODEL_CARD.md")
    return 0


def _pct(x: float | None) -> str:
    return "—" if x is None else f"{100 * x:.1f} %"


def _model_card(name: str, seed: int, config: dict, summary: dict, evals: dict) -> str:
    algo, noise = EXPERIMENTS[name]
    lines = [
        f"# {algo.upper()} pursuer, trained on the simple map{' with lidar noise' if noise else ''}",
        "",
        "Actor network only (20 -> 400 -> 300 -> 2, ReLU, tanh), as written by `agents.export_actor`;",
        "load it with `agents.load_policy(\"actor.pt\")` or pass it to `uavsim evaluate` / `uavsim record`.",
        "",
        "## Training",
        f"- command: `python tools/reproduce.py train {name} --seed {seed}` "
        f"(= `uavsim train --algo {algo} --scenario simple{' --noise' if noise else ''} --seed {seed}`)",
        f"- scenario: `scenarios/simple.json`; lidar noise: {'on (sigma 0.05)' if noise else 'off'}",
        f"- seed: {seed}; episodes: {summary['episodes']}; env steps: {summary['total_steps']:,}",
        f"- wall-clock: {summary['wall_time_s'] / 60:.1f} min on a 2-core CPU ({platform.processor() or platform.machine()})",
        f"- final training success rate (last 100 episodes): {_pct(summary['final_success_rate'])}",
    ]
    for level, m in summary["milestones"].items():
        lines.append(f"- reached {level} training success: " + (
            "not reached" if m is None else
            f"episode {m['episode']}, {m['total_steps']:,} env steps, {m['wall_time_s'] / 60:.1f} min"))
    lines += ["", "## Agent config", "```json", json.dumps(config.get("agent_config", {}), indent=2), "```", ""]
    lines += ["## Evaluation (deterministic policy, seed %d)" % EVAL_SEED, "",
              "| map | episodes | success | collision | out of bounds | timeout | mean steps | mean path |",
              "|---|---|---|---|---|---|---|---|"]
    for label, e in evals.items():
        lines.append(f"| {label} | {e['episodes']} | {_pct(e['success_rate'])} | {_pct(e['collision_rate'])} | "
                     f"{_pct(e['out_of_bounds_rate'])} | {_pct(e['timeout_rate'])} | {e['mean_steps']:.1f} | "
                     f"{e['mean_path_length']:.1f} |")
    if not evals:
        lines.append("| (not evaluated yet) | | | | | | | |")
    return "\n".join(lines) + "\n"


def report(seed: int, gifs: bool) -> int:
    RESULTS.mkdir(parents=True, exist_ok=True)
    trained = [n for n in EXPERIMENTS if (run_dir(n, seed) / "metrics.csv").exists()]
    if not trained:
        print("nothing trained yet")
        return 1
    # training curves like Figs. 6, 7 and 9, 10
    for group, names in (("curves-simple", [n for n in ("td3", "mptd3") if n in trained]),
                         ("curves-noise", [n for n in ("mptd3", "mptd3-noise") if n in trained])):
        if names:
            _cli(["plot", *[str(run_dir(n, seed)) for n in names], "--out", str(RESULTS / f"{group}.png")])
    if gifs:
        best = "mptd3" if "mptd3" in trained else trained[0]
        ckpt = str(run_dir(best, seed) / "checkpoint.pt")
        for scenario in ("simple", "complex"):
            _cli(["record", ckpt, "--scenario", scenario, "--out", str(RESULTS / f"flight-{best}-{scenario}.gif"),
                  "--episodes", str(GIF_EPISODES), "--seed", "7", "--size", "400"])
    (ROOT / "docs" / "RESULTS.md").write_text(_results_md(seed, trained))
    print(f"written {ROOT / 'docs' / 'RESULTS.md'}")
    return 0


def _results_md(seed: int, trained: list[str]) -> str:
    lines = ["# Reproducing MPTD3 (Sec. 5 of the paper)", "",
             "Made by `python tools/reproduce.py report` from the runs in `runs/repro/` and the evaluation",
             "files in `docs/results/`. Every number below is measured; nothing is copied from the paper",
             "except the column labelled *paper*.", "",
             "## Test success rates (1000 episodes, deterministic policy)", "",
             "| agent (trained on simple) | test map | noise | ours | paper | collision | out of bounds | timeout | mean steps |",
             "|---|---|---|---|---|---|---|---|---|"]
    for name in trained:
        for scenario, noise in EVAL_GRID:
            p = _eval_path(name, seed, scenario, noise)
            if not p.exists():
                continue
            e = json.loads(p.read_text())
            lines.append(f"| {name} | {scenario} | {'yes' if noise else 'no'} | **{_pct(e['success_rate'])}** | "
                         f"{PAPER.get((name, scenario, noise), '—')} | {_pct(e['collision_rate'])} | "
                         f"{_pct(e['out_of_bounds_rate'])} | {_pct(e['timeout_rate'])} | {e['mean_steps']:.1f} |")
    lines += ["", "## Training", "",
              "| run | episodes | env steps | wall-clock | final success (last 100) | 90 % reached | 95 % reached |",
              "|---|---|---|---|---|---|---|"]
    for name in trained:
        s = _training_summary(run_dir(name, seed))

        def ms(m):
            return "not reached" if m is None else (
                f"ep {m['episode']}, {m['total_steps']:,} steps, {m['wall_time_s'] / 60:.1f} min")

        lines.append(f"| {name} (seed {seed}) | {s['episodes']} | {s['total_steps']:,} | {s['wall_time_s'] / 60:.1f} min | "
                     f"{_pct(s['final_success_rate'])} | {ms(s['milestones']['90%'])} | {ms(s['milestones']['95%'])} |")
    lines += ["", "### Training outcomes by phase (blocks of %d episodes)" % PHASE, "",
              "| run | episodes | success | mean steps of captures | timeout | out of bounds | collision |",
              "|---|---|---|---|---|---|---|"]
    for name in trained:
        for block in _phases(run_dir(name, seed) / "metrics.csv"):
            lines.append(f"| {name} | {block['first']}–{block['last']} | {_pct(block['success'])} | "
                         f"{block['capture_steps']:.0f} | {block['timeout']} | {block['out_of_bounds']} | "
                         f"{block['collision']} |")
    lines += ["", "Wall-clock is the trainer's own clock (cumulative across resumes) on this project's 2-core CPU",
              "machine, which other work shared at times; treat it as an upper bound.", ""]
    for group, title in (("curves-simple", "TD3 vs MPTD3, simple map, no noise (cf. Figs. 6, 7)"),
                         ("curves-noise", "MPTD3 with and without lidar noise (cf. Figs. 9, 10)")):
        if (RESULTS / f"{group}.png").exists():
            lines += [f"### {title}", "", f"![{title}](results/{group}.png)", ""]
    for gif in sorted(RESULTS.glob("flight-*.gif")):
        algo, scenario = gif.stem.split("-")[1:3]
        lines += [f"### {algo.upper()} in the {scenario} map", "",
                  f"{GIF_EPISODES} consecutive episodes from seed 7, as they came (the HUD names each outcome; "
                  f"final frames with the whole path: `{gif.stem}_ep*.png`).", "",
                  f"![{gif.stem}](results/{gif.name})", ""]
    notes = ROOT / "docs" / "results" / "NOTES.md"
    if notes.exists():
        lines += [notes.read_text()]
    return "\n".join(lines) + "\n"


def status(seed: int) -> int:
    for name in EXPERIMENTS:
        out = run_dir(name, seed)
        if (out / "metrics.csv").exists():
            s = _training_summary(out)
            print(f"{name:12s} {s['episodes']:5d} episodes  {s['total_steps']:9,d} steps  "
                  f"{s['wall_time_s'] / 60:6.1f} min  success(last100) {_pct(s['final_success_rate'])}")
        else:
            print(f"{name:12s} not started")
        for scenario, noise in EVAL_GRID:
            p = _eval_path(name, seed, scenario, noise)
            if p.exists():
                e = json.loads(p.read_text())
                print(f"    eval {scenario:8s} noise={'on ' if noise else 'off'} {_pct(e['success_rate'])}")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("part", choices=("train", "evaluate", "export", "report", "all", "status"))
    parser.add_argument("names", nargs="*", help=f"experiments (default all): {', '.join(EXPERIMENTS)}")
    parser.add_argument("--seed", type=int, default=0, help="training seed (default 0)")
    parser.add_argument("--episodes", type=int, default=2000, help="training episodes (default 2000, N_e)")
    parser.add_argument("--eval-episodes", type=int, default=1000, help="test episodes (default 1000)")
    parser.add_argument("--threads", type=int, default=1, help="torch threads per process (default 1)")
    parser.add_argument("--no-progress", action="store_true")
    parser.add_argument("--no-gifs", action="store_true")
    parser.add_argument("--force", action="store_true", help="re-run evaluations that exist")
    args = parser.parse_args(argv)
    names = args.names or list(EXPERIMENTS)
    for n in names:
        if n not in EXPERIMENTS:
            parser.error(f"unknown experiment {n!r}; choose from {', '.join(EXPERIMENTS)}")
    os.chdir(ROOT)
    if args.part == "train":
        if len(names) != 1 and args.names:
            parser.error("train takes one experiment per invocation")
        for n in names:
            rc = train(n, args.episodes, args.seed, args.threads, not args.no_progress)
            if rc:
                return rc
        return 0
    if args.part == "evaluate":
        return evaluate(names, args.seed, args.eval_episodes, args.threads, args.force)
    if args.part == "export":
        return export(names, args.seed)
    if args.part == "report":
        return report(args.seed, not args.no_gifs)
    if args.part == "status":
        return status(args.seed)
    for n in names:  # all
        rc = train(n, args.episodes, args.seed, args.threads, not args.no_progress)
        if rc:
            return rc
    return (evaluate(names, args.seed, args.eval_episodes, args.threads, args.force)
            or export(names, args.seed) or report(args.seed, not args.no_gifs))


if __name__ == "__main__":
    sys.exit(main())
