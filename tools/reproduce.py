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
    python tools/reproduce.py diagnose             # why the failures happen (tools/diagnose_reward.py)
    python tools/reproduce.py export               # actors + model cards -> models/
    python tools/reproduce.py report               # docs/RESULTS.md, curves, GIFs
    python tools/reproduce.py all                  # everything above, in order
    python tools/reproduce.py status               # what is done

Beyond the paper, two ablations test what docs/RESULTS.md found, each a change in the training
scenario file only (``train mptd3-kT30``, ``train mptd3-kT30-walls``; not part of ``all``).

Runs live in runs/repro/NAME-sSEED (one uavsim train run directory each). git keeps each run's
config.json, metrics.csv and final checkpoint.pt (weights, critics included), not its replay
file (about 25 MB): a run interrupted on this machine resumes; to extend a finished run elsewhere,
train it again from its seed.
"""
from __future__ import annotations

import argparse
import csv
import json
import os
import platform
import sys
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
RUNS = ROOT / "runs" / "repro"
RESULTS = ROOT / "docs" / "results"
MODELS = ROOT / "models"
EVAL_SEED = 12345
"""Seed of the first evaluation episode: disjoint from the training seeds (0...)."""

@dataclass(frozen=True)
class Experiment:
    """One training run of the reproduction, and the maps its agent is tested on."""

    algo: str
    noise: bool = False
    """Lidar noise during training."""
    scenario: str = "simple"
    """Training map: a bundled name or a path (relative to the checkout)."""
    test_maps: tuple[tuple[str, str], ...] = (("simple", "simple"), ("complex", "complex"))
    """(label, scenario) pairs: the labels are the table's 'test map' column and the eval file names."""
    ablation: str | None = None
    """None for the paper's experiments; else what the run changes (a 'Beyond the paper' row)."""


WALL_MAPS = (("simple", "scenarios/simple-walls.json"), ("complex", "scenarios/complex-walls.json"))
EXPERIMENTS: dict[str, Experiment] = {
    "td3": Experiment("td3"),
    "mptd3": Experiment("mptd3"),
    "mptd3-noise": Experiment("mptd3", noise=True),
    # Ablations testing RESULTS.md's findings, each a change in the scenario file only; the agent
    # config is the paper's. Not part of `all` unless named.
    "mptd3-kT30": Experiment("mptd3", scenario="scenarios/simple-kT30.json",
                             ablation="k_T = 30 (capture outweighs following)"),
    "mptd3-kT30-walls": Experiment("mptd3", scenario="scenarios/simple-kT30-walls.json", test_maps=WALL_MAPS,
                                   ablation="k_T = 30, and the lidar sees the arena walls (tested so too)"),
}
PAPER_EXPERIMENTS = [n for n, e in EXPERIMENTS.items() if e.ablation is None]
GIF_EPISODES = 3
"""Consecutive episodes per GIF, as they come (no picking of seeds or outcomes)."""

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


def _rel(path: Path) -> str:
    """A path as the commands and result files record it: relative to the checkout."""
    return str(path.relative_to(ROOT)) if path.is_relative_to(ROOT) else str(path)


def model_dir(name: str) -> Path:
    return MODELS / f"{name}-simple"


def policy_file(name: str, seed: int) -> Path | None:
    """The run's checkpoint, or else the actor exported from it to models/ (same weights)."""
    for path in (run_dir(name, seed) / "checkpoint.pt", model_dir(name) / "actor.pt"):
        if path.exists():
            return path
    return None


def train(name: str, episodes: int, seed: int, threads: int, progress: bool) -> int:
    exp = EXPERIMENTS[name]
    out = run_dir(name, seed)
    common = ["--threads", str(threads)] + ([] if progress else ["--no-progress"])
    if (out / "checkpoint.pt").exists():
        done = _episodes_done(out)
        if done >= episodes:
            print(f"{out}: already trained ({done} episodes)")
            return 0
        return _cli(["train", "--resume", _rel(out), "--episodes", str(episodes)] + common)
    argv = ["train", "--algo", exp.algo, "--scenario", exp.scenario, "--episodes", str(episodes), "--seed", str(seed),
            "--out", _rel(out)] + common
    if exp.noise:
        argv.append("--noise")
    return _cli(argv)


def _episodes_done(out: Path) -> int:
    metrics = out / "metrics.csv"
    if not metrics.exists():
        return 0
    with metrics.open() as f:
        return sum(1 for _ in csv.DictReader(f))


def _eval_path(name: str, seed: int, label: str, noise: bool) -> Path:
    return RESULTS / f"eval-{name}-s{seed}-{label}{'-noise' if noise else ''}.json"


def eval_grid(name: str) -> list[tuple[str, str, bool]]:
    """(map label, scenario, noise) of every test of an experiment: each test map, noise off and on."""
    return [(label, scenario, noise) for label, scenario in EXPERIMENTS[name].test_maps for noise in (False, True)]


def evaluate(names: list[str], seed: int, episodes: int, threads: int, force: bool) -> int:
    RESULTS.mkdir(parents=True, exist_ok=True)
    for name in names:
        ckpt = policy_file(name, seed)
        if ckpt is None or _episodes_done(run_dir(name, seed)) == 0:
            print(f"{name}: not trained yet ({run_dir(name, seed)} has no checkpoint), skipped")
            continue
        trained = _episodes_done(run_dir(name, seed))
        for label, scenario, noise in eval_grid(name):
            out = _eval_path(name, seed, label, noise)
            if out.exists() and not force:
                done = json.loads(out.read_text())
                if done.get("episodes") == episodes and done.get("meta", {}).get("trained_episodes") == trained:
                    continue  # this test of this agent is done; a longer-trained agent is tested anew
            argv = ["evaluate", _rel(ckpt), "--scenario", scenario, "--episodes", str(episodes),
                    "--seed", str(EVAL_SEED), "--out", _rel(out), "--threads", str(threads)]
            t0 = time.perf_counter()
            rc = _cli(argv + (["--noise"] if noise else ["--no-noise"]))  # explicit: the default is "as trained"
            if rc:
                return rc
            data = json.loads(out.read_text())
            data.setdefault("meta", {})["wall_clock_s"] = round(time.perf_counter() - t0, 1)
            data["meta"]["trained_episodes"] = trained
            from agents.checkpoint import atomic_write_text

            atomic_write_text(out, json.dumps(data, indent=2) + "\n")
    return 0


DIAGNOSE_MAPS = (("simple", False), ("complex", True))
"""(map, exits too) of tools/diagnose_reward.py runs: timeouts dominate on simple, exits on complex."""


def _diagnose_path(name: str, seed: int, label: str) -> Path:
    return RESULTS / f"diagnose-{name}-s{seed}-{label}.json"


def diagnose(names: list[str], seed: int, episodes: int, threads: int, force: bool, progress: bool = True) -> int:
    """Counterfactuals at the failures of each agent (tools/diagnose_reward.py: why it times out,
    where it leaves the arena), on the test episodes of the evaluation (same seed)."""
    sys.path.insert(0, str(ROOT / "tools"))
    import diagnose_reward

    for name in names:
        ckpt = run_dir(name, seed) / "checkpoint.pt"  # the critics are needed: an exported actor will not do
        if not ckpt.exists():
            print(f"{name}: no training checkpoint ({ckpt} missing), skipped")
            continue
        trained = _episodes_done(run_dir(name, seed))
        for label, scenario in EXPERIMENTS[name].test_maps:
            exits = dict(DIAGNOSE_MAPS).get(label)
            if exits is None:
                continue
            out = _diagnose_path(name, seed, label)
            if out.exists() and not force:
                meta = json.loads(out.read_text())["meta"]
                if meta.get("trained_episodes") == trained and meta["episodes"] == episodes:
                    continue  # this agent is diagnosed; a longer-trained one is diagnosed anew
            argv = [_rel(ckpt), "--scenario", scenario, "--no-noise", "--episodes", str(episodes), "--seed",
                    str(EVAL_SEED), "--out", _rel(out), "--threads", str(threads)] + (["--exits"] if exits else []) \
                + ([] if progress else ["--no-progress"])
            print("$ python tools/diagnose_reward.py " + " ".join(argv), flush=True)
            rc = diagnose_reward.main(argv)
            if rc:
                return rc
            data = json.loads(out.read_text())
            data["meta"].update(checkpoint=_rel(ckpt), trained_episodes=trained)
            from agents.checkpoint import atomic_write_text

            atomic_write_text(out, json.dumps(data, indent=2) + "\n")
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
        dest = model_dir(name)
        if ckpt.exists():
            dest.mkdir(parents=True, exist_ok=True)
            agents.export_actor(ckpt, dest / "actor.pt")
        elif not (dest / "actor.pt").exists():
            print(f"{name}: not trained yet, skipped")
            continue
        config = json.loads((out / "config.json").read_text())
        summary = _training_summary(out)
        evals = {}
        for label, scenario, noise in eval_grid(name):
            p = _eval_path(name, seed, label, noise)
            if p.exists():
                evals[f"{Path(scenario).stem}{' + noise' if noise else ''}"] = json.loads(p.read_text())
        agents.checkpoint.atomic_write_text(dest / "MODEL_CARD.md", _model_card(name, seed, config, summary, evals))
        print(f"exported {dest / 'actor.pt'} and MODEL_CARD.md")
    return 0


def _pct(x: float | None) -> str:
    return "—" if x is None else f"{100 * x:.1f} %"


def _model_card(name: str, seed: int, config: dict, summary: dict, evals: dict) -> str:
    exp = EXPERIMENTS[name]
    algo, noise = exp.algo, exp.noise
    scenario = exp.scenario if exp.scenario.endswith(".json") else f"scenarios/{exp.scenario}.json"
    lines = [
        f"# {algo.upper()} pursuer, trained on the simple map{' with lidar noise' if noise else ''}"
        + (f" — ablation: {exp.ablation}" if exp.ablation else ""),
        "",
        "Actor network only (20 -> 400 -> 300 -> 2, ReLU, tanh), as written by `agents.export_actor`;",
        "load it with `agents.load_policy(\"actor.pt\")` or pass it to `uavsim evaluate` / `uavsim record`.",
        "",
        "## Training",
        f"- command: `python tools/reproduce.py train {name} --seed {seed}` "
        f"(= `uavsim train --algo {algo} --scenario {exp.scenario}{' --noise' if noise else ''} --seed {seed}`)",
        f"- scenario: `{scenario}`; lidar noise: {'on (sigma 0.05)' if noise else 'off'}",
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


CURVES = (
    ("curves-simple", ("td3", "mptd3"), "TD3 vs MPTD3, simple map, no noise (cf. Figs. 6, 7)"),
    ("curves-noise", ("mptd3", "mptd3-noise"), "MPTD3 with and without lidar noise (cf. Figs. 9, 10)"),
    ("curves-ablations", ("mptd3", "mptd3-kT30", "mptd3-kT30-walls"), "MPTD3 and the two ablations (beyond the paper; with k_T = 30 their returns are on another scale: compare steps and success)"),
)
GIF_AGENT = "mptd3"
"""The agent flown in the GIFs: the paper's MPTD3 (shipped as the demo agent)."""


def report(seed: int, gifs: bool) -> int:
    from agents.checkpoint import atomic_write_text

    RESULTS.mkdir(parents=True, exist_ok=True)
    trained = [n for n in EXPERIMENTS if (run_dir(n, seed) / "metrics.csv").exists()]
    if not trained:
        print("nothing trained yet")
        return 1
    for group, names, _ in CURVES:  # training curves like Figs. 6, 7 and 9, 10
        names = [n for n in names if n in trained]
        if len(names) > 1:
            _cli(["plot", *[_rel(run_dir(n, seed)) for n in names], "--out", _rel(RESULTS / f"{group}.png")])
    if gifs and GIF_AGENT in trained:
        policy = _rel(policy_file(GIF_AGENT, seed))
        for scenario in ("simple", "complex"):
            _cli(["record", policy, "--scenario", scenario,
                  "--out", _rel(RESULTS / f"flight-{GIF_AGENT}-{scenario}.gif"),
                  "--episodes", str(GIF_EPISODES), "--seed", "7", "--size", "400"])
    atomic_write_text(RESULTS.parent / "RESULTS.md", _results_md(seed, trained))
    print(f"written {_rel(RESULTS.parent / 'RESULTS.md')}")
    return 0


def _eval_rows(names: list[str], seed: int, paper_column: bool) -> list[str]:
    rows = []
    for name in names:
        for label, scenario, noise in eval_grid(name):
            p = _eval_path(name, seed, label, noise)
            if not p.exists():
                continue
            e = json.loads(p.read_text())
            paper = f" {PAPER.get((name, label, noise), '—')} |" if paper_column else ""
            rows.append(f"| {name} | {Path(scenario).stem} | {'yes' if noise else 'no'} | **{_pct(e['success_rate'])}** |{paper} "
                        f"{_pct(e['collision_rate'])} | {_pct(e['out_of_bounds_rate'])} | {_pct(e['timeout_rate'])} | "
                        f"{e['mean_steps']:.1f} | {e.get('meta', {}).get('trained_episodes', '?')} |")
    return rows


def _med(summary: dict, key: str, spec: str = ".1f") -> str:
    s = summary.get(key) or {}
    return "—" if s.get("median") is None else f"{s['median']:{spec}} [{s['min']:{spec}}, {s['max']:{spec}}]"


def _diagnose_md(trained: list[str], seed: int) -> list[str]:
    """The tables of tools/diagnose_reward.py's results (RESULTS.md's findings 1 and 2 cite them)."""
    found = [(n, Path(dict(EXPERIMENTS[n].test_maps)[label]).stem, json.loads(_diagnose_path(n, seed, label).read_text()))
             for n in trained for label, _ in DIAGNOSE_MAPS if _diagnose_path(n, seed, label).exists()]
    if not found:
        return []
    lines = ["### Why the timeouts: following vs chasing (tools/diagnose_reward.py)", "",
             "Every timed-out test episode (no noise, the same 1000 episodes as the table above) is replayed",
             "bit-exactly to step 250 and branched: the agent *follows* on to the time limit, or a plain",
             "pure-pursuit controller (full throttle, turn at the Eq. 7 limit towards the evader, no avoidance)",
             "*chases*. Returns are discounted (gamma 0.99) from step 250, plus the critic's bootstrap min Q where",
             "the branch is cut by the time limit, as in the TD3 target. Medians [min, max]. The k_T columns",
             "rescale only the terminal reward of the same two behaviours (critic and policy unchanged).", "",
             "| agent | map | timeouts | chase captures | steps to capture | G follow | G chase | chase better at k_T = 10 / 20 / 30 | critic min Q, step 250 |",
             "|---|---|---|---|---|---|---|---|---|"]
    for name, label, d in found:
        b = d["branches"]
        if not b.get("states"):
            lines.append(f"| {name} | {label} | 0 | — | — | — | — | — | — |")
            continue
        better = " / ".join(_pct(b["chase_beats_follow_by_k_T"][k]) for k in sorted(b["chase_beats_follow_by_k_T"], key=float))
        lines.append(f"| {name} | {label} | {b['states']} | {_pct(b['chase_capture_fraction'])} | "
                     f"{_med(b, 'chase_steps_to_capture', '.0f')} | {_med(b, 'G_follow')} | {_med(b, 'G_chase')} | "
                     f"{better} | {_med(b, 'q_pi_at_branch')} |")
    exits = [(n, label, d["exits"]["summary"]) for n, label, d in found if d.get("exits")]
    if exits:
        lines += ["", "### Where they leave the arena (tools/diagnose_reward.py --exits)", "",
                  "At the step each out-of-bounds test episode ends. Medians [min, max].", "",
                  "| agent | map | exits | obstacle surface within r_cap | its distance | that obstacle's gap to the wall | "
                  "every ray read clear | crossing angle (deg) | evader distance |",
                  "|---|---|---|---|---|---|---|---|---|"]
        for name, label, e in exits:
            lines.append(f"| {name} | {label} | {e['exits']} | {_pct(e['obstacle_within_lidar_range_fraction'])} | "
                         f"{_med(e, 'nearest_obstacle_surface')} | {_med(e, 'nearest_obstacle_wall_gap')} | "
                         f"{_pct(e['last_obs_lidar_all_clear_fraction'])} | {_med(e, 'crossing_angle_deg', '.0f')} | "
                         f"{_med(e, 'evader_distance')} |")
    return lines + [""]


def _results_md(seed: int, trained: list[str]) -> str:
    head = "| agent (trained on simple) | test map | noise | ours |"
    tail = " collision | out of bounds | timeout | mean steps | trained episodes |"
    lines = ["# Reproducing MPTD3 (Sec. 5 of the paper)", "",
             "Made by `python tools/reproduce.py report` from the runs in `runs/repro/` and the evaluation",
             "files in `docs/results/`. Every number below is measured; nothing is copied from the paper",
             "except the column labelled *paper*. Each agent is the last checkpoint of its run (no checkpoint",
             f"picking), tested once for 1000 episodes with the deterministic policy from seed {EVAL_SEED}.", "",
             "## Test success rates (the paper's experiments)", "",
             head + " paper |" + tail, "|---" * 10 + "|"]
    lines += _eval_rows([n for n in trained if n in PAPER_EXPERIMENTS], seed, paper_column=True)
    ablations = [n for n in trained if n not in PAPER_EXPERIMENTS]
    if ablations:
        lines += ["", "## Beyond the paper: ablations", "",
                  "Same algorithm, hyperparameters and seed as the `mptd3` row; each changes its training scenario",
                  "file only. Not the paper's setting, so they are kept out of the table above.", ""]
        lines += [f"- `{n}`: {EXPERIMENTS[n].ablation}; trained on `{EXPERIMENTS[n].scenario}`, tested on "
                  + ", ".join(f"`{sc}`" for _, sc in EXPERIMENTS[n].test_maps) for n in ablations]
        lines += ["", head + tail, "|---" * 9 + "|"]
        lines += _eval_rows(ablations, seed, paper_column=False)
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
    lines += ["", "Wall-clock is the trainer's own clock (cumulative across resumes) on this project's 2-core CPU",
              "machine, shared by two or more runs at a time; treat it as an upper bound.", "",
              "### Training outcomes by phase (blocks of %d episodes)" % PHASE, "",
              "| run | episodes | success | mean steps of captures | timeout | out of bounds | collision |",
              "|---|---|---|---|---|---|---|"]
    for name in trained:
        for block in _phases(run_dir(name, seed) / "metrics.csv"):
            lines.append(f"| {name} | {block['first']}–{block['last']} | {_pct(block['success'])} | "
                         f"{block['capture_steps']:.0f} | {block['timeout']} | {block['out_of_bounds']} | "
                         f"{block['collision']} |")
    lines.append("")
    lines += _diagnose_md(trained, seed)
    for group, _, title in CURVES:
        if (RESULTS / f"{group}.png").exists():
            lines += [f"### {title}", "", f"![{title}](results/{group}.png)", ""]
    for scenario in ("simple", "complex"):
        gif = RESULTS / f"flight-{GIF_AGENT}-{scenario}.gif"
        if gif.exists():
            lines += [f"### {GIF_AGENT.upper()} in the {scenario} map", "",
                      f"{GIF_EPISODES} consecutive episodes from seed 7, as they came (the HUD names each outcome; "
                      f"final frames with the whole path: `{gif.stem}_ep*.png`).", "",
                      f"![{gif.stem}](results/{gif.name})", ""]
    notes = RESULTS / "NOTES.md"
    if notes.exists():
        lines += [notes.read_text()]
    return "\n".join(lines) + "\n"


def status(seed: int) -> int:
    for name in EXPERIMENTS:
        out = run_dir(name, seed)
        if (out / "metrics.csv").exists():
            s = _training_summary(out)
            print(f"{name:16s} {s['episodes']:5d} episodes  {s['total_steps']:9,d} steps  "
                  f"{s['wall_time_s'] / 60:6.1f} min  success(last100) {_pct(s['final_success_rate'])}")
        else:
            print(f"{name:16s} not started")
        for label, _, noise in eval_grid(name):
            p = _eval_path(name, seed, label, noise)
            if p.exists():
                e = json.loads(p.read_text())
                print(f"    eval {label:8s} noise={'on ' if noise else 'off'} {_pct(e['success_rate'])}"
                      f"  (agent of {e.get('meta', {}).get('trained_episodes', '?')} episodes)")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("part", choices=("train", "evaluate", "diagnose", "export", "report", "all", "status"))
    parser.add_argument("names", nargs="*",
                        help=f"experiments: {', '.join(EXPERIMENTS)} (default: the paper's, {', '.join(PAPER_EXPERIMENTS)}, "
                             "for train and all; every trained one for the other parts)")
    parser.add_argument("--seed", type=int, default=0, help="training seed (default 0)")
    parser.add_argument("--episodes", type=int, default=2000, help="training episodes (default 2000, N_e)")
    parser.add_argument("--eval-episodes", type=int, default=1000, help="test episodes (default 1000)")
    parser.add_argument("--threads", type=int, default=1, help="torch threads per process (default 1)")
    parser.add_argument("--no-progress", action="store_true")
    parser.add_argument("--no-gifs", action="store_true")
    parser.add_argument("--force", action="store_true", help="re-run evaluations that exist")
    args = parser.parse_args(argv)
    names = args.names or (PAPER_EXPERIMENTS if args.part in ("train", "all") else list(EXPERIMENTS))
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
    if args.part == "diagnose":
        return diagnose(names, args.seed, args.eval_episodes, args.threads, args.force, not args.no_progress)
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
            or diagnose(names, args.seed, args.eval_episodes, args.threads, args.force, not args.no_progress)
            or export(names, args.seed) or report(args.seed, not args.no_gifs))


if __name__ == "__main__":
    sys.exit(main())
