"""Fault injection: kill a real training run at random moments, resume it, check what it left.

    python tools/fault_inject.py [--rounds 8] [--episodes 30] [--checkpoint-every 5] [--seed 0]
                                 [--min-delay 1] [--max-delay 12] [--no-reference] [--out DIR]

Runs ``python -m uavsim train`` (the pursuit env on the simple map, tiny networks, so a run takes
a minute) as a subprocess, and ``--rounds`` times: waits a random delay, then sends SIGKILL or
SIGTERM (chosen at random), and starts it again: ``--resume`` when the folder holds a checkpoint,
else a fresh start in the same folder. The delay counts from the process start for a quarter
of the kills (``--startup-share``), else from when the trainer took the run folder's lock, so kills land during start-up, before the first save, during saves and mid-episode. A SIGTERM'd
run must exit 143 after saving. After the rounds the run is resumed to its episode budget
without kills. Then it checks:

- metrics.csv: the episodes are exactly 1..N (none missing, none twice), ``total_steps`` rises
  strictly and equals the running sum of ``steps``;
- the checkpoint loads with its replay (``agents.load_checkpoint``), at episode N with the last
  row's total_steps, the replay holds one transition per step (while under its capacity); no
  hidden ``.tmp`` file and exactly one replay file are left;
- with the reference run (default): a second, never-interrupted run of the same seed gives the
  same metrics (wall time aside) up to the first SIGTERM that interrupted an episode, and
  throughout when only SIGKILLs were sent (``--signals SIGKILL``): a SIGKILL costs nothing but
  time (resume from the last save is bit-exact); a SIGTERM mid-episode saves that episode's
  learning (network updates, RNG draws) but drops its transitions and metrics row, so the run
  continues validly but is no longer the uninterrupted run's twin.

Prints one line per round and a summary; exits 1 if any check fails. The random choices come
from ``--seed``, so a failing sequence can be replayed.
"""
from __future__ import annotations

import argparse
import csv
import os
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TRAIN = ["--scenario", "simple", "--no-progress", "--no-tensorboard", "--set", "hidden_sizes=[32,32]",
         "--set", "learning_starts=300", "--set", "batch_size=32"]


def train_cmd(run: Path, episodes: int, every: int, seed: int) -> list[str]:
    if (run / "checkpoint.pt").exists():
        return ["train", "--resume", str(run), "--no-progress", "--no-tensorboard"]
    return ["train", "--out", str(run), "--episodes", str(episodes), "--checkpoint-every", str(every),
            "--seed", str(seed), *TRAIN]


def start(argv: list[str], log) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "uavsim", *argv], cwd=ROOT, stdout=log, stderr=log,
                            stdin=subprocess.DEVNULL)


def rows(run: Path) -> list[dict[str, str]]:
    path = run / "metrics.csv"
    if not path.exists():
        return []
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def check_metrics(table: list[dict[str, str]], episodes: int) -> list[str]:
    problems = []
    numbers = [int(r["episode"]) for r in table]
    if numbers != list(range(1, episodes + 1)):
        dup = sorted({n for n in numbers if numbers.count(n) > 1})
        missing = sorted(set(range(1, episodes + 1)) - set(numbers))
        problems.append(f"metrics.csv episodes are not 1..{episodes}: {len(numbers)} rows, duplicates {dup[:10]}, "
                        f"missing {missing[:10]}")
    total = 0
    for r in table:
        total += int(r["steps"])
        if int(r["total_steps"]) != total:
            problems.append(f"metrics.csv episode {r['episode']}: total_steps {r['total_steps']} != running sum "
                            f"{total} of steps")
            break
    return problems


def check_checkpoint(run: Path, table: list[dict[str, str]]) -> tuple[list[str], dict]:
    import torch

    from agents import load_checkpoint

    torch.set_num_threads(1)
    problems = []
    agent, data = load_checkpoint(run / "checkpoint.pt")
    progress = data["progress"]
    last = table[-1] if table else {"episode": "0", "total_steps": "0"}
    if progress["episode"] != int(last["episode"]) or progress["total_steps"] != int(last["total_steps"]):
        problems.append(f"checkpoint at episode {progress['episode']} / {progress['total_steps']} steps, metrics end "
                        f"at {last['episode']} / {last['total_steps']}")
    capacity = getattr(agent.replay, "capacity", None)
    if capacity is None or progress["total_steps"] <= capacity:
        if len(agent.replay) != progress["total_steps"]:
            problems.append(f"replay holds {len(agent.replay)} transitions for {progress['total_steps']} steps")
    temps = [p.name for p in run.iterdir() if p.name.startswith(".") and p.name.endswith(".tmp")]
    if temps:
        problems.append(f"temp files left: {temps}")
    replays = [p.name for p in run.glob("checkpoint-replay-*.npz")]
    if len(replays) != 1:
        problems.append(f"{len(replays)} replay files: {replays}")
    return problems, progress


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--rounds", type=int, default=8, help="kills (default 8)")
    p.add_argument("--episodes", type=int, default=30, help="episode budget of the run (default 30)")
    p.add_argument("--checkpoint-every", type=int, default=5, help="checkpoint every K episodes (default 5)")
    p.add_argument("--seed", type=int, default=0, help="seed of the run and of the kill schedule (default 0)")
    p.add_argument("--min-delay", type=float, default=0.2, help="shortest wait before a kill, s (default 0.2)")
    p.add_argument("--max-delay", type=float, default=6.0, help="longest wait before a kill, s (default 6)")
    p.add_argument("--startup-share", type=float, default=0.25,
                   help="share of kills timed from the process start (during start-up) rather than from "
                        "when it took the run folder's lock (default 0.25)")
    p.add_argument("--signals", default="SIGKILL,SIGTERM", help="signals to choose from (default SIGKILL,SIGTERM)")
    p.add_argument("--no-reference", action="store_true", help="skip the uninterrupted reference run")
    p.add_argument("--out", default=None, help="work folder (default a temporary one, removed at the end)")
    args = p.parse_args(argv)
    rng = random.Random(args.seed)
    signals = [getattr(signal, name) for name in args.signals.split(",")]
    term_saves: list[int] = []  # rows at each SIGTERM handled mid-run (a save of a partial episode's learning)
    work = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="fault-inject-"))
    work.mkdir(parents=True, exist_ok=True)
    run = work / "run"
    log = open(work / "train.log", "a")
    load = os.getloadavg()
    print(f"fault injection: {args.rounds} kills of 'uavsim train' ({args.episodes} episodes, checkpoint every "
          f"{args.checkpoint_every}), delays {args.min_delay}-{args.max_delay} s, seed {args.seed}; "
          f"{os.cpu_count()} CPUs, load average {load[0]:.2f}")
    problems: list[str] = []
    kills = {"SIGKILL": 0, "SIGTERM": 0}
    started = time.monotonic()
    for k in range(1, args.rounds + 1):
        resumed = (run / "checkpoint.pt").exists()
        before = len(rows(run))
        proc = start(train_cmd(run, args.episodes, args.checkpoint_every, args.seed), log)
        delay = rng.uniform(args.min_delay, args.max_delay)
        sig = rng.choice(signals)
        during_startup = rng.random() < args.startup_share
        if not during_startup:  # the delay counts from when it holds the run folder's lock (training)
            lock = run / ".train.lock"
            end = time.monotonic() + 300
            while time.monotonic() < end and proc.poll() is None:
                if lock.exists() and f'"pid": {proc.pid}' in lock.read_text(errors="replace"):
                    break
                time.sleep(0.05)
        try:
            rc = proc.wait(timeout=delay)
            what = f"finished by itself (rc {rc}) before the kill"
        except subprocess.TimeoutExpired:
            proc.send_signal(sig)
            try:
                rc = proc.wait(timeout=120)
            except subprocess.TimeoutExpired:
                proc.kill()
                rc = proc.wait()
                problems.append(f"round {k}: {sig.name} did not stop the run within 120 s")
            kills[sig.name] += 1
            what = f"{sig.name} {delay:.1f} s after {'the start' if during_startup else 'taking the lock'} -> rc {rc}"
            expected = -signal.SIGKILL if sig == signal.SIGKILL else 143
            # a SIGTERM during start-up (before the handler is installed) kills like SIGKILL
            if rc != expected and not (sig == signal.SIGTERM and rc == -signal.SIGTERM):
                problems.append(f"round {k}: {sig.name} gave exit code {rc}, expected {expected}")
        now = rows(run)
        if what.startswith("SIGTERM") and rc == 143:
            term_saves.append(len(now))
        state = "checkpoint" if (run / "checkpoint.pt").exists() else "no checkpoint"
        print(f"round {k}: {'resume' if resumed else 'start'} at {before} rows, {what}; {len(now)} rows, {state}")
        problems += [f"round {k}: {m}" for m in check_metrics(now, len(now))]
        if rc == 0:
            break
    proc = start(train_cmd(run, args.episodes, args.checkpoint_every, args.seed), log)
    rc = proc.wait(timeout=1800)
    print(f"final run to the budget: rc {rc}")
    if rc != 0:
        problems.append(f"the final resume exited {rc} (see {work / 'train.log'})")
    table = rows(run)
    problems += check_metrics(table, args.episodes)
    progress = {}
    try:
        found, progress = check_checkpoint(run, table)
        problems += found
    except Exception as exc:  # noqa: BLE001  (the report says what went wrong)
        problems.append(f"checkpoint does not load: {exc}")
    faulted_s = time.monotonic() - started
    same, same_text = None, ""
    if not args.no_reference:
        ref = work / "reference"
        ref_proc = start(train_cmd(ref, args.episodes, args.checkpoint_every, args.seed), log)
        ref_rc = ref_proc.wait(timeout=1800)
        strip = [{k: v for k, v in r.items() if k != "wall_time"} for r in table]
        ref_rows = [{k: v for k, v in r.items() if k != "wall_time"} for r in rows(ref)]
        first = next((i + 1 for i, (a, b) in enumerate(zip(strip, ref_rows)) if a != b), None)
        if first is None and len(strip) != len(ref_rows):
            first = min(len(strip), len(ref_rows)) + 1
        same = ref_rc == 0 and first is None
        # a SIGTERM mid-episode saves the learning of the partial episode (network updates, RNG
        # draws) without its transitions or row: the run continues validly but is no longer the
        # uninterrupted run's twin after that episode. Up to it, and with SIGKILLs only, it must be.
        allowed = min(term_saves) if term_saves else None
        if ref_rc != 0 or (first is not None and (allowed is None or first <= allowed)):
            problems.append(f"the killed-and-resumed run differs from the uninterrupted one (rc {ref_rc}; first "
                            f"different episode: {first}; first SIGTERM save at episode {allowed})")
        same_text = ("identical" if same else f"identical through episode {first - 1}, the first SIGTERM save at "
                     f"episode {allowed}")
    log.close()
    print(f"summary: {kills['SIGKILL']} SIGKILL + {kills['SIGTERM']} SIGTERM; run completed "
          f"{len(table)}/{args.episodes} episodes, {progress.get('total_steps', '?')} steps, in {faulted_s:.0f} s; "
          f"metrics rows 1..{len(table)} without duplicates or gaps and total_steps monotone: "
          f"{not any('metrics.csv' in m for m in problems)}; checkpoint loads: "
          f"{not any('checkpoint' in m and 'metrics' not in m for m in problems)}; against an uninterrupted run: "
          f"{same_text if same is not None else 'not checked'}")
    for m in problems:
        print(f"PROBLEM: {m}")
    print("PASS" if not problems else "FAIL")
    if not args.out and not problems:
        shutil.rmtree(work, ignore_errors=True)
    elif problems:
        print(f"work folder kept: {work}")
    return 0 if not problems else 1


if __name__ == "__main__":
    sys.exit(main())
