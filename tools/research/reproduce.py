"""Reproduce the MPTD3 paper's experiments (Sec. 5) and write docs/RESULTS.md, in the uavsim
checkout that holds the current folder (its root or a folder in it): the runs, results and
models it reads and writes are that checkout's runs/repro, docs/results and models/.

The paper's protocol, with its hyperparameters (Table 1, the defaults of agents.config): train
TD3 and MPTD3 on the simple map without noise, and MPTD3 with lidar noise, 2000 episodes each;
test each deterministic policy for 1000 episodes on the simple and the complex map, with and
without noise; report the rates beside the paper's, training curves, GIFs, and the steps and
time to 90 % and 95 % training success. Two ablations change the training scenario file only
(not part of ``all``). One training run per invocation; every part resumes or skips what is
done. git keeps each run's config.json, metrics.csv and final checkpoint.pt, not its replay file.
"""
from __future__ import annotations

import argparse
import csv
import json
import os
import sys
import time
from pathlib import Path

from agents.fileio import atomic_write_json as write_json
from agents.fileio import atomic_write_text as write_text
from research import layout as L
from research.experiments import EXPERIMENTS, GIF_EPISODES, PAPER_EXPERIMENTS
from research.report import CURVES, GIF_AGENT, GIF_MODEL, experiment_card, results_md
from uavsim.app.evaluation.results import SEEDING
from uavsim.app.evaluation.results import pct
from uavsim.app.zoo.cards import training_summary


def _log(command: str) -> None:
    """Print the command that does the same as the next step (the log of a reproduction)."""
    print(f"$ {command}", flush=True)


def policy_file(name: str, seed: int) -> Path | None:
    """The run's checkpoint, or else the actor exported from it to models/ (same weights)."""
    for path in (L.run_dir(name, seed) / "checkpoint.pt", L.model_dir(name) / "actor.pt"):
        if path.exists():
            return path
    return None


def train(name: str, episodes: int, seed: int, threads: int, progress: bool) -> int:
    from uavsim.app.training.runs import resume_run, train_run

    exp = EXPERIMENTS[name]
    out = L.run_dir(name, seed)
    if (out / "checkpoint.pt").exists():
        done = _episodes_done(out)
        if done >= episodes:
            print(f"{out}: already trained ({done} episodes)")
            return 0
        _log(f"uavsim train --resume {L.rel(out)} --episodes {episodes} --threads {threads}")
        result, _ = resume_run(L.rel(out), episodes=episodes, progress=progress, threads=threads)
    else:
        sets = "".join(f" --set {item}" for item in exp.agent)
        _log(f"uavsim train --algo {exp.algo} --scenario {exp.scenario} --episodes {episodes} --seed {seed} "
             f"--out {L.rel(out)} --threads {threads}{' --noise' if exp.noise else ''}{sets}")
        result, _ = train_run(algo=exp.algo, scenario=exp.scenario, noise=True if exp.noise else None,
                              episodes=episodes, seed=seed, out=L.rel(out), progress=progress, threads=threads,
                              overrides=list(exp.agent))
    print(f"{'interrupted' if result.interrupted else 'done'}: {result.episodes} episodes, {result.total_steps} "
          f"steps, success rate (last 100) {result.success_rate:.2%}", file=sys.stderr)
    return 130 if result.interrupted else 0


def _episodes_done(out: Path) -> int:
    metrics = out / "metrics.csv"
    if not metrics.exists():
        return 0
    with metrics.open() as f:
        return sum(1 for _ in csv.DictReader(f))


def evaluate(names: list[str], seed: int, episodes: int, threads: int, force: bool) -> int:
    from uavsim.app.evaluation.checkpoint import evaluate_checkpoint

    L.RESULTS.mkdir(parents=True, exist_ok=True)
    for name in names:
        ckpt = policy_file(name, seed)
        if ckpt is None or _episodes_done(L.run_dir(name, seed)) == 0:
            print(f"{name}: not trained yet ({L.run_dir(name, seed)} has no checkpoint), skipped")
            continue
        trained = _episodes_done(L.run_dir(name, seed))
        for label, scenario, noise in L.eval_grid(name):
            out = L.eval_path(name, seed, label, noise)
            if out.exists() and not force:
                done = json.loads(out.read_text())
                if _current(done.get("meta", {}), done.get("episodes"), episodes, trained):
                    continue  # this test of this agent is done; a longer-trained agent is tested anew
            _log(f"uavsim evaluate {L.rel(ckpt)} --scenario {scenario} --episodes {episodes} --seed {L.EVAL_SEED} "
                 f"--out {L.rel(out)} --threads {threads} {'--noise' if noise else '--no-noise'}")
            t0 = time.perf_counter()
            # noise explicit, both ways: the default is "as trained"
            ev = evaluate_checkpoint(L.rel(ckpt), scenario=scenario, episodes=episodes, noise=noise, seed=L.EVAL_SEED,
                                     out=L.rel(out), threads=threads)
            data = ev.result.to_dict()
            data["meta"]["wall_clock_s"] = round(time.perf_counter() - t0, 1)
            data["meta"]["trained_episodes"] = trained
            write_json(out, data)
    return 0


def _current(meta: dict, done_episodes, episodes: int, trained: int) -> bool:
    """A result file that needs no redoing: as many episodes, the agent as trained now, and the
    evaluation protocol of today (files from before episode i was seeded seed + i are redone)."""
    return done_episodes == episodes and meta.get("trained_episodes") == trained and meta.get("seeding") == SEEDING


def diagnose(names: list[str], seed: int, episodes: int, threads: int, force: bool, progress: bool = True) -> int:
    """Counterfactuals at the failures of each agent (``research.diagnose``: why it times out,
    where it leaves the arena), on the test episodes of the evaluation (same seed)."""
    from research.diagnose import diagnose_checkpoint

    for name in names:
        ckpt = L.run_dir(name, seed) / "checkpoint.pt"  # the critics are needed: an exported actor will not do
        if not ckpt.exists():
            print(f"{name}: no training checkpoint ({ckpt} missing), skipped")
            continue
        trained = _episodes_done(L.run_dir(name, seed))
        for label, scenario in EXPERIMENTS[name].test_maps:
            exits = dict(L.DIAGNOSE_MAPS).get(label)
            if exits is None:
                continue
            out = L.diagnose_path(name, seed, label)
            if out.exists() and not force:
                meta = json.loads(out.read_text())["meta"]
                if _current(meta, meta.get("episodes"), episodes, trained):
                    continue  # this agent is diagnosed; a longer-trained one is diagnosed anew
            _log(f"python tools/diagnose_reward.py {L.rel(ckpt)} --scenario {scenario} --no-noise --episodes {episodes} "
                 f"--seed {L.EVAL_SEED} --out {L.rel(out)} --threads {threads}{' --exits' if exits else ''}")
            diagnose_checkpoint(L.rel(ckpt), scenario=scenario, noise=False, episodes=episodes, seed=L.EVAL_SEED,
                                exits=exits, out=out, threads=threads, progress=progress,
                                extra_meta={"checkpoint": L.rel(ckpt), "trained_episodes": trained})
    return 0


def export(names: list[str], seed: int) -> int:
    import agents

    for name in names:
        out = L.run_dir(name, seed)
        ckpt = out / "checkpoint.pt"
        dest = L.model_dir(name)
        if ckpt.exists():
            dest.mkdir(parents=True, exist_ok=True)
            agents.export_actor(ckpt, dest / "actor.pt")
        elif not (dest / "actor.pt").exists():
            print(f"{name}: not trained yet, skipped")
            continue
        config = json.loads((out / "config.json").read_text())
        summary = training_summary(out)
        evals = {}
        for label, scenario, noise in L.eval_grid(name):
            p = L.eval_path(name, seed, label, noise)
            if p.exists():
                evals[f"{Path(scenario).stem}{' + noise' if noise else ''}"] = json.loads(p.read_text())
        write_text(dest / "MODEL_CARD.md", experiment_card(name, seed, config, summary, evals))
        print(f"exported {dest / 'actor.pt'} and MODEL_CARD.md")
    return 0


def report(seed: int, gifs: bool) -> int:
    from uavsim.app.plots.curves import plot_curves
    from uavsim.app.recording.video import record

    L.RESULTS.mkdir(parents=True, exist_ok=True)
    trained = [n for n in EXPERIMENTS if (L.run_dir(n, seed) / "metrics.csv").exists()]
    if not trained:
        print("nothing trained yet")
        return 1
    for group, names, _ in CURVES:  # training curves like Figs. 6, 7 and 9, 10
        names = [n for n in names if n in trained]
        if len(names) > 1:
            dirs, png = [L.rel(L.run_dir(n, seed)) for n in names], L.rel(L.RESULTS / f"{group}.png")
            _log(f"uavsim plot {' '.join(dirs)} --out {png}")
            plot_curves(dirs, png)
    if L.STUDY.exists():  # the study's arms: IQM over seeds with bands
        from research.study_report import study_curves

        png = L.RESULTS / f"{L.STUDY_CURVES}.png"
        if study_curves(L.study_folders(), png):
            print(f"study curves (IQM over seeds, 95 % bands): {L.rel(png)}")
    if gifs and (L.MODELS / GIF_MODEL).is_dir():
        policy = GIF_MODEL
        for scenario in ("simple", "complex"):
            gif = L.rel(L.RESULTS / f"flight-{GIF_AGENT}-{scenario}.gif")
            _log(f"uavsim record {policy} --scenario {scenario} --out {gif} --episodes {GIF_EPISODES} --seed 7 --size 400")
            record(policy, scenario=scenario, out=gif, episodes=GIF_EPISODES, seed=7, size=400)
    write_text(L.RESULTS.parent / "RESULTS.md", results_md(seed, trained))
    print(f"written {L.rel(L.RESULTS.parent / 'RESULTS.md')}")
    return 0


def status(seed: int) -> int:
    for name in EXPERIMENTS:
        out = L.run_dir(name, seed)
        if (out / "metrics.csv").exists():
            s = training_summary(out)
            print(f"{name:16s} {s['episodes']:5d} episodes  {s['total_steps']:9,d} steps  "
                  f"{s['wall_time_s'] / 60:6.1f} min  success(last100) {pct(s['final_success_rate'])}")
        else:
            print(f"{name:16s} not started")
        for label, _, noise in L.eval_grid(name):
            p = L.eval_path(name, seed, label, noise)
            if p.exists():
                e = json.loads(p.read_text())
                print(f"    eval {label:8s} noise={'on ' if noise else 'off'} {pct(e['success_rate'])}"
                      f"  (agent of {e.get('meta', {}).get('trained_episodes', '?')} episodes)")
    return 0


PARTS = {
    "train": "train one experiment to --episodes (resumes an interrupted run; skips a finished one)",
    "evaluate": "test every trained agent: --eval-episodes x its test maps x noise off/on (skips what is done)",
    "diagnose": "replay and branch each agent's failures (research.diagnose) on its test maps",
    "export": "copy each trained actor to models/NAME-simple/actor.pt with a model card",
    "report": "write docs/RESULTS.md, training curves and GIFs from what is there",
    "all": "train, evaluate, diagnose, export, report the paper's experiments: on a 2-core CPU about "
           "1-2.5 h of training per experiment (three of them) plus about 1 h of tests",
    "status": "print what is trained and evaluated",
    "verify": "re-run committed eval files (FILES, default all) with today's code and print the episodes that "
              "differ; --episodes N: their first N; --write: store today's figures and per-episode record",
}


def build_parser() -> argparse.ArgumentParser:
    verbs = "\n".join(f"  {part:9s} {what}" for part, what in PARTS.items())
    parser = argparse.ArgumentParser(prog="reproduce.py", description=__doc__.split("\n\n")[0],
                                     epilog="parts:\n" + verbs, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("part", choices=tuple(PARTS), help="what to do (see the list below)")
    parser.add_argument("names", nargs="*",
                        help=f"experiments: {', '.join(EXPERIMENTS)} (default: the paper's, {', '.join(PAPER_EXPERIMENTS)}, "
                             "for train and all; every trained one for the other parts); for verify: eval JSON files")
    parser.add_argument("--seed", type=int, default=0, help="training seed (default 0)")
    parser.add_argument("--episodes", type=int, default=None,
                        help="training episodes (default 2000, N_e); for verify: the first N test episodes of each file")
    parser.add_argument("--eval-episodes", type=int, default=1000, help="test episodes (default 1000)")
    parser.add_argument("--threads", type=int, default=1, help="torch threads per process (default 1)")
    parser.add_argument("--no-progress", action="store_true")
    parser.add_argument("--no-gifs", action="store_true")
    parser.add_argument("--force", action="store_true", help="re-run evaluations that exist")
    parser.add_argument("--write", action="store_true", help="verify: write today's figures into each file")
    parser.add_argument("--workers", type=int, default=1, help="verify: evaluation processes (default 1)")
    parser.add_argument("--summary", default=None, metavar="FILE",
                        help="verify: also write what it found as JSON (docs/results/verify.json, which RESULTS.md quotes)")
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_intermixed_args(argv)  # options between the part and its names too
    try:
        root = L.find_checkout()
    except L.NotACheckout as exc:
        print(f"reproduce.py: error: {exc}", file=sys.stderr)
        return 2
    if args.part == "verify":
        from uavsim.app.evaluation.verify import verify

        files = [str(Path(f).resolve()) for f in args.names]  # named from the caller's folder
        os.chdir(root)
        try:
            return verify([L.rel(Path(f)) for f in files], root, episodes=args.episodes, write=args.write,
                          workers=args.workers, threads=args.threads,
                          summary=Path(args.summary) if args.summary else None)
        except ValueError as exc:
            print(f"reproduce.py: error: {exc}", file=sys.stderr)
            return 2
    if args.episodes is None:
        args.episodes = 2000
    names = args.names or (PAPER_EXPERIMENTS if args.part in ("train", "all") else list(EXPERIMENTS))
    for n in names:
        if n not in EXPERIMENTS:
            parser.error(f"unknown experiment {n!r}; choose from {', '.join(EXPERIMENTS)}")
    if args.part == "train" and len(names) != 1 and args.names:
        parser.error("train takes one experiment per invocation")
    os.chdir(root)
    try:
        return run_part(args.part, names, args)
    except ValueError as exc:  # a checkpoint, scenario or config that cannot be used
        print(f"reproduce.py: error: {exc}", file=sys.stderr)
        return 2


def run_part(part: str, names: list[str], args: argparse.Namespace) -> int:
    progress = not args.no_progress
    if part in ("train", "all"):
        for n in names:
            rc = train(n, args.episodes, args.seed, args.threads, progress)
            if rc:
                return rc
        if part == "train":
            return 0
    if part == "evaluate":
        return evaluate(names, args.seed, args.eval_episodes, args.threads, args.force)
    if part == "diagnose":
        return diagnose(names, args.seed, args.eval_episodes, args.threads, args.force, progress)
    if part == "export":
        return export(names, args.seed)
    if part == "report":
        return report(args.seed, not args.no_gifs)
    if part == "status":
        return status(args.seed)
    return (evaluate(names, args.seed, args.eval_episodes, args.threads, args.force)
            or diagnose(names, args.seed, args.eval_episodes, args.threads, args.force, progress)
            or export(names, args.seed) or report(args.seed, not args.no_gifs))
