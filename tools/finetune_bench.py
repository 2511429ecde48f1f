"""How fast a shipped agent adapts to a map it never saw: `uavsim train --init-from` against a
from-scratch run on the same map, both measured here, in the same run of this script.

    python tools/finetune_bench.py --model mptd3-kT30-walls-simple --count 38 --out ~/finetune

1. The map: the first feasible draw of ``--count`` circles from ``--layout-seed`` (default 20000:
   outside the density suite's held-out seeds 10000-10049, so no shipped agent trained or was
   chosen on it), drawn as `uavsim maps benchmark` draws its maps.
2. Before: the model's capture on that map (``--test-episodes`` episodes, seed 12345 + i).
3. Fine-tune: ``uavsim train --init-from MODEL --scenario MAP`` (with ``--init-from``'s
   fine-tuning settings, ``agents.warmstart.FINETUNE_DEFAULTS``, unless ``--set`` changes them:
   ``--set bc_alpha=0 --set warmup_actions=random --set learning_starts=2000`` is TD3's own start),
   tested every ``--eval-every`` episodes on ``--eval-episodes`` episodes of the map (seeds
   1000000 + i, apart from the test's).
4. Scratch: ``uavsim train`` on the map with the model's training settings, the same tests, cut
   at ``--scratch-minutes`` of its own clock (SIGINT: it saves and can be resumed).
5. After: the fine-tuned agent on the map, and on the maps the model knew (``--known``), beside
   the model itself on those maps, all measured here.

Prints a table and writes OUT/finetune-bench.json. Minutes are the trainer's own clock
(metrics.csv's wall_time at the first evaluation reaching ``--target`` capture), one torch
thread, on this machine; on a shared machine they run long.
"""
from __future__ import annotations

import argparse
import csv
import json
import os
import platform
import signal
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
UAVSIM = [sys.executable, "-m", "uavsim"]


def _run(args: list[str], log: Path, budget_s: float | None = None) -> int:
    """Run a uavsim command, its output to ``log``; SIGINT after ``budget_s`` seconds (it saves)."""
    with log.open("w") as out:
        proc = subprocess.Popen([*UAVSIM, *args], stdout=out, stderr=subprocess.STDOUT, cwd=ROOT)
        start = time.monotonic()
        while proc.poll() is None:
            if budget_s is not None and time.monotonic() - start > budget_s:
                proc.send_signal(signal.SIGINT)
                return proc.wait()
            time.sleep(2.0)
        return proc.returncode


def _capture(path: Path) -> float:
    return float(json.loads(path.read_text())["capture_rate"])


def _evaluate(policy: str, scenario: str, episodes: int, out: Path, log: Path) -> float:
    code = _run(["evaluate", policy, "--scenario", scenario, "--episodes", str(episodes), "--seed", "12345",
                 "--out", str(out), "--overwrite", "--no-progress"], log)
    if code != 0:
        raise SystemExit(f"evaluate {policy} on {scenario} failed (exit {code}); see {log}")
    return _capture(out)


def _first_reaching(run: Path, target: float) -> dict | None:
    """The first evaluation of ``run`` at or above ``target`` capture, with the trainer's minutes then."""
    evals = run / "evaluations.csv"
    if not evals.exists():
        return None
    with (run / "metrics.csv").open(newline="") as f:
        clock = {int(r["episode"]): float(r["wall_time"]) for r in csv.DictReader(f)}
    with evals.open(newline="") as f:
        for row in csv.DictReader(f):
            if float(row["success_rate"]) >= target:
                episode = int(row["episode"])
                return {"episode": episode, "total_steps": int(row["total_steps"]),
                        "capture": float(row["success_rate"]), "minutes": clock.get(episode, float("nan")) / 60}
    return None


def _trained_minutes(run: Path) -> tuple[int, float]:
    with (run / "metrics.csv").open(newline="") as f:
        rows = list(csv.DictReader(f))
    return (int(rows[-1]["episode"]), float(rows[-1]["wall_time"]) / 60) if rows else (0, 0.0)


def _write_map(out: Path, count: int, layout_seed: int) -> Path:
    sys.path.insert(0, str(ROOT))
    from agents.fileio import atomic_write_text
    from uavsim.app.density.suite import SuiteSpec, draw_layout, layout_doc

    spec = SuiteSpec(layout_seed=layout_seed)
    lo, hi = SuiteSpec().seed_range
    layout, reason = draw_layout(spec, count, 0)
    if layout is None:
        raise SystemExit(f"--count {count}: no feasible layout from seed {layout_seed}: {reason}")
    if lo <= layout.seed <= hi:
        raise SystemExit(f"--layout-seed {layout_seed}: draws seed {layout.seed}, one of the held-out suite's")
    doc = layout_doc(layout.obstacles, spec, count, layout.seed)
    path = out / f"{doc['name']}.json"
    atomic_write_text(path, json.dumps(doc, indent=2) + "\n")
    return path


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--model", default="mptd3-kT30-walls-simple", help="a model that ships networks.pt, or a run folder")
    p.add_argument("--settings", nargs="*", default=["detect_walls=true", "k_T=30"], metavar="KEY=VALUE",
                   help="the from-scratch run's env settings: the model's training settings (default: the walls agent's)")
    p.add_argument("--count", type=int, default=38, help="circles of the new map (default 38: about a third covered)")
    p.add_argument("--layout-seed", type=int, default=20000, help="first generator seed of the map (default 20000)")
    p.add_argument("--episodes", type=int, default=300, help="fine-tuning episodes (default 300)")
    p.add_argument("--scratch-episodes", type=int, default=2000, help="from-scratch episodes at most (default 2000)")
    p.add_argument("--scratch-minutes", type=float, default=60.0, help="from-scratch clock budget (default 60)")
    p.add_argument("--eval-every", type=int, default=10)
    p.add_argument("--eval-episodes", type=int, default=50)
    p.add_argument("--target", type=float, default=0.95, help="capture rate to reach (default 0.95)")
    p.add_argument("--test-episodes", type=int, default=500, help="episodes of each test (default 500)")
    p.add_argument("--known", nargs="*", default=["simple-walls", "complex-walls"], help="maps the model knew")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--skip-scratch", action="store_true", help="fine-tune and tests only")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", dest="overrides",
                   help="an agent config key for the fine-tuning run only (uavsim train --set), e.g. "
                        "bc_alpha=10 or actor_warmup_updates=2000; repeatable")
    p.add_argument("--env-kwargs", nargs="*", default=[], metavar="KEY=VALUE", dest="env_overrides",
                   help="env settings for the fine-tuning run only, over those the model trained with "
                        "(uavsim train --env-kwargs), e.g. k_T=100")
    p.add_argument("--out", type=Path, required=True)
    a = p.parse_args(argv)
    a.out.mkdir(parents=True, exist_ok=True)
    out = a.out.resolve()
    scenario = str(_write_map(out, a.count, a.layout_seed))
    common = ["--scenario", scenario, "--seed", str(a.seed), "--eval-every", str(a.eval_every),
              "--eval-episodes", str(a.eval_episodes), "--no-progress", "--no-tensorboard", "--threads", "1"]
    report: dict = {"model": a.model, "map": Path(scenario).name, "count": a.count, "target": a.target,
                    "finetune_set": list(a.overrides), **({"finetune_env": list(a.env_overrides)} if a.env_overrides else {}),
                    "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs"}
    print(f"map {Path(scenario).name}; testing {a.model} before fine-tuning", flush=True)
    report["before"] = _evaluate(a.model, scenario, a.test_episodes, out / "before.json", out / "before.log")

    tuned = out / "finetune"
    if not (tuned / "checkpoint.pt").exists():
        print(f"fine-tuning {a.model} for {a.episodes} episodes", flush=True)
        sets = [arg for item in a.overrides for arg in ("--set", item)]
        if a.env_overrides:
            sets += ["--env-kwargs", *a.env_overrides]
        code = _run(["train", "--init-from", a.model, "--episodes", str(a.episodes), "--out", str(tuned), *common, *sets],
                    out / "finetune.log")
        if code != 0:
            raise SystemExit(f"fine-tuning failed (exit {code}); see {out / 'finetune.log'}")
    report["finetune"] = {"reached": _first_reaching(tuned, a.target), "trained": _trained_minutes(tuned)}
    ckpt = str(tuned / "checkpoint.pt")
    report["after"] = {"map": _evaluate(ckpt, scenario, a.test_episodes, out / "after-map.json", out / "after.log")}
    report["known"] = {}
    for known in a.known:
        report["known"][known] = {
            "model": _evaluate(a.model, known, a.test_episodes, out / f"model-{known}.json", out / "known.log"),
            "finetuned": _evaluate(ckpt, known, a.test_episodes, out / f"after-{known}.json", out / "known.log")}

    if not a.skip_scratch:
        scratch = out / "scratch"
        print(f"from scratch, at most {a.scratch_minutes:g} min", flush=True)
        if (scratch / "checkpoint.pt").exists():
            args = ["train", "--resume", str(scratch), "--no-progress", "--no-tensorboard", "--threads", "1"]
        else:
            args = ["train", "--episodes", str(a.scratch_episodes), "--out", str(scratch), *common,
                    "--env-kwargs", *a.settings]
        _run(args, out / "scratch.log", budget_s=a.scratch_minutes * 60)
        report["scratch"] = {"reached": _first_reaching(scratch, a.target), "trained": _trained_minutes(scratch)}

    from agents.fileio import atomic_write_text

    atomic_write_text(out / "finetune-bench.json", json.dumps(report, indent=2) + "\n")
    _print(report)
    return 0


def _print(r: dict) -> None:
    def reached(part: dict) -> str:
        hit, (episodes, minutes) = part["reached"], part["trained"]
        if hit is None:
            return f"not reached in {episodes} episodes ({minutes:.1f} min)"
        return f"{hit['minutes']:.1f} min (episode {hit['episode']}, {hit['total_steps']:,} steps; eval {hit['capture']:.0%})"

    print(f"\n{r['model']} on {r['map']} ({r['count']} circles), machine: {r['machine']}")
    if r.get("finetune_set"):
        print(f"  fine-tuned with --set {' --set '.join(r['finetune_set'])}")
    if r.get("finetune_env"):
        print(f"  fine-tuned with --env-kwargs {' '.join(r['finetune_env'])}")
    print(f"  capture before fine-tuning: {r['before']:.1%}")
    print(f"  fine-tune to {r['target']:.0%} capture: {reached(r['finetune'])}")
    if "scratch" in r:
        print(f"  from scratch to {r['target']:.0%}:     {reached(r['scratch'])}")
    print(f"  capture after fine-tuning on the map: {r['after']['map']:.1%}")
    for known, v in r["known"].items():
        print(f"  {known}: model {v['model']:.1%}, fine-tuned {v['finetuned']:.1%} ({100 * (v['finetuned'] - v['model']):+.1f} points)")


if __name__ == "__main__":
    raise SystemExit(main())
