"""Fault injection: kill real training runs at random moments, resume them, check what they left.

    python tools/fault_inject.py campaign [--kills 104] [--seed 0] [--out DIR] [--no-sweep]
    python tools/fault_inject.py [--rounds 8] [--episodes 30] [--checkpoint-every 5] [--seed 0]
                                 [--min-delay 1] [--max-delay 12] [--no-reference] [--out DIR]

``campaign`` (``campaign_main`` below; docs/RELIABILITY.md has its figures): at least ``--kills``
SIGKILL / SIGTERM / SIGINT (one or two) over several tiny ``uavsim train`` runs (checkpoint
every episode, evaluation every 5) and a one-trial ``uavsim sweep``, each kill timed at random
from the start or from the moment the trainer took the run folder's lock, or *inside a save*:
a ``sitecustomize.py`` that only this harness puts on the child's PYTHONPATH pauses
``os.replace`` of a chosen file (checkpoint.pt, its replay npz, evaluations.csv, best.pt,
.best-previous.pt, config.json, metrics.csv) for a moment before and after the rename and
drops a marker file, and the kill lands in that pause; or the instant a hidden temp file of
the atomic writer appears (a kill mid-write). After every kill it checks the files (every
checkpoint, best.pt, metrics.csv, evaluations.csv and config.json parses, metrics rows are
contiguous, the lock is free, no process of the killed tree survives) and the episodes lost
(metrics rows past the checkpoint: at most ``--checkpoint-every`` for a kill, none for a handled
signal); each run is then resumed to its budget and the SIGKILL-only runs compared with an
uninterrupted reference (metrics.csv but wall time, evaluations.csv, best.pt, every tensor and
RNG state of the final checkpoint). Prints a table; exits 1 on any stuck run, corrupt file,
loss beyond the window or difference.

The single-run mode below (the default) is the older, smaller test:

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
import contextlib
import csv
import json
import os
import random
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any, Callable, Sequence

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
    return _verdict(problems, work, keep=bool(args.out))


# =========================================================================== the kill campaign
TINY_RUN = ["--scenario", "simple", "--no-progress", "--no-tensorboard", "--threads", "1",
            "--set", "hidden_sizes=[32,32]", "--set", "learning_starts=300", "--set", "batch_size=32",
            "--env-kwargs", "max_steps=100", "--checkpoint-every", "1", "--eval-every", "5", "--eval-episodes", "2"]
"""A run of a few seconds: 32-32 networks, 100-step episodes, a checkpoint every episode, an
evaluation (2 test episodes) every 5."""
CHECKPOINT_EVERY, EVAL_EVERY = 1, 5
SAVED_FILES = ("checkpoint.pt", "checkpoint-replay-*.npz", "evaluations.csv", "best.pt", ".best-previous.pt",
               "config.json", "metrics.csv")
"""The files whose ``os.replace`` an in-save kill targets (fnmatch patterns of the file name)."""
RARE = {".best-previous.pt", "config.json", "metrics.csv", "best.pt"}
"""Replaced once per start or only on a new best: their first replace is the target."""
PAUSE_S = 0.3
HOOK = '''"""Put on a child's PYTHONPATH by tools/fault_inject.py only: with FI_PAUSE_PATTERN set, every
os.replace onto a file whose name matches it drops a marker file in FI_MARKER_DIR and pauses
FI_PAUSE_S before the rename ("pre": the temp file complete, the target still the old one) and
after it ("post": the new file in place, the save's next step not yet taken), so the harness can
kill the process inside a save. Nothing else changes: the run computes what it would without it."""
import fnmatch
import itertools
import os
import time

_pattern = os.environ.get("FI_PAUSE_PATTERN")
if _pattern:
    _real_replace, _pause = os.replace, float(os.environ.get("FI_PAUSE_S", "0.3"))
    _markers, _count = os.environ["FI_MARKER_DIR"], itertools.count(1)

    def _mark(tag):
        open(os.path.join(_markers, tag), "w").close()

    def _replace(src, dst, *args, **kwargs):
        if not fnmatch.fnmatch(os.path.basename(os.fspath(dst)), _pattern):
            return _real_replace(src, dst, *args, **kwargs)
        n = next(_count)
        _mark(f"{os.getpid()}-{n}-pre")
        time.sleep(_pause)
        _real_replace(src, dst, *args, **kwargs)
        _mark(f"{os.getpid()}-{n}-post")
        time.sleep(_pause)

    os.replace = _replace
'''


def is_temp(name: str) -> bool:
    """A hidden temp file of ``agents.fileio.atomic_write`` (``.<name>.<random>.tmp``)."""
    return name.startswith(".") and name.endswith(".tmp")


# --------------------------------------------------------------------------- checking a run folder
def _read_csv(path: Path) -> list[list[str]]:
    with open(path, newline="") as f:
        return list(csv.reader(f))


def check_metrics_file(path: Path) -> tuple[list[str], int, int]:
    """(problems, rows, total_steps of the last row) of a metrics.csv: the exact header, every row
    complete and numeric where it should be, episodes 1..N in order, total_steps the running sum
    of steps. A problem here is a corrupt file."""
    from agents.metrics import METRICS_HEADER

    try:
        table = _read_csv(path)
    except (OSError, csv.Error, UnicodeDecodeError) as exc:
        return [f"{path.name}: unreadable ({exc})"], 0, 0
    if not table or tuple(table[0]) != METRICS_HEADER:
        return [f"{path.name}: header is {table[0] if table else 'missing'}, not {','.join(METRICS_HEADER)}"], 0, 0
    problems, total = [], 0
    for n, row in enumerate(table[1:], start=1):
        if len(row) != len(METRICS_HEADER):
            problems.append(f"{path.name} line {n + 1}: {len(row)} fields, expected {len(METRICS_HEADER)}")
            break
        try:
            episode, steps, total_steps = int(row[0]), int(row[1]), int(row[2])
            [float(c) for i, c in enumerate(row) if i != 4 and c != ""]
        except ValueError as exc:
            problems.append(f"{path.name} line {n + 1}: not a number ({exc})")
            break
        total += steps
        if episode != n:
            problems.append(f"{path.name} line {n + 1}: episode {episode} where {n} was due (rows not contiguous)")
            break
        if total_steps != total:
            problems.append(f"{path.name} episode {episode}: total_steps {total_steps} != running sum {total}")
            break
    return problems, len(table) - 1, total


def check_evaluations_file(path: Path, every: int) -> tuple[list[str], list[list[str]]]:
    """(problems, rows) of an evaluations.csv: the current header, complete parseable rows at
    episodes every, 2 every, ... in order."""
    from agents.evalcb import EVAL_HEADER, read_evaluations

    try:
        table = _read_csv(path)
    except (OSError, csv.Error, UnicodeDecodeError) as exc:
        return [f"{path.name}: unreadable ({exc})"], []
    if not table or tuple(table[0]) != EVAL_HEADER:
        return [f"{path.name}: header is {table[0] if table else 'missing'}, not {','.join(EVAL_HEADER)}"], []
    rows = table[1:]
    parsed = read_evaluations(path)
    if len(parsed) != len(rows):
        return [f"{path.name}: {len(rows) - len(parsed)} of {len(rows)} rows do not parse"], rows
    episodes = [r.episode for r in parsed]
    if episodes != [every * (i + 1) for i in range(len(episodes))]:
        return [f"{path.name}: evaluations at episodes {episodes}, not every {every}"], rows
    return [], rows


def check_run_files(run: Path, *, eval_every: int | None = EVAL_EVERY, final: bool = False,
                    window: int | None = None) -> dict[str, Any]:
    """What a run folder holds after a kill (or, ``final``, after its last resume).

    Returns ``{"corrupt": [...], "lost": int | None, "lost_problem": str | None, "rows": N,
    "checkpoint_episode": E, "notes": [...]}``. Corrupt: a checkpoint that does not load with its
    replay, a best.pt / .best-previous.pt that does not load as a policy or names no evaluation,
    a metrics.csv, evaluations.csv or config.json that does not parse, metrics rows not contiguous,
    a checkpoint ahead of metrics.csv. Lost: metrics rows past the checkpoint (a resume redoes
    them); over ``window`` it is a problem. ``final``: also no temp file, one replay file, no
    .best-previous.pt, the replay holding one transition per step, best.pt the last best row.
    """
    from agents.checkpoint import CheckpointError, load_checkpoint, load_policy, read_file

    corrupt: list[str] = []
    notes: list[str] = []
    out: dict[str, Any] = {"corrupt": corrupt, "notes": notes, "lost": None, "lost_problem": None, "rows": 0,
                           "checkpoint_episode": None}
    if not run.exists():
        return out
    config = run / "config.json"
    if config.exists():
        try:
            if not isinstance(json.loads(config.read_text()), dict):
                corrupt.append("config.json: not a JSON object")
        except (OSError, ValueError) as exc:
            corrupt.append(f"config.json: does not parse ({exc})")
    metrics = run / "metrics.csv"
    if metrics.exists():
        found, out["rows"], last_total = check_metrics_file(metrics)
        corrupt += found
    ckpt = run / "checkpoint.pt"
    if ckpt.exists():
        try:
            agent, data = load_checkpoint(ckpt)
            progress = data["progress"]
            out["checkpoint_episode"] = episode = int(progress["episode"])
            if episode > out["rows"]:
                corrupt.append(f"checkpoint.pt at episode {episode}, metrics.csv has {out['rows']} rows")
            else:
                out["lost"] = out["rows"] - episode
                if window is not None and out["lost"] > window:
                    out["lost_problem"] = (f"{out['lost']} finished episodes past the checkpoint (episode {episode}), "
                                           f"window {window}")
            if final:
                if out["rows"] != episode or int(progress["total_steps"]) != last_total:
                    corrupt.append(f"checkpoint at {episode} / {progress['total_steps']} steps, metrics end at "
                                   f"{out['rows']} / {last_total}")
                if len(agent.replay) != int(progress["total_steps"]):
                    corrupt.append(f"replay holds {len(agent.replay)} transitions for {progress['total_steps']} steps")
        except CheckpointError as exc:
            corrupt.append(f"checkpoint.pt: {exc}")
    elif metrics.exists() and out["rows"]:
        notes.append("metrics rows without a checkpoint")
    best_episode = None
    for name in ("best.pt", ".best-previous.pt"):
        if (run / name).exists():
            try:
                load_policy(run / name)
                episode = int(read_file(run / name)["eval"]["episode"])
                best_episode = episode if name == "best.pt" else best_episode
            except (CheckpointError, KeyError, TypeError, ValueError) as exc:
                corrupt.append(f"{name}: {exc}")
    if eval_every:
        evals = run / "evaluations.csv"
        rows: list[list[str]] = []
        if evals.exists():
            found, rows = check_evaluations_file(evals, eval_every)
            corrupt += found
        if final:
            best_rows = [int(r[0]) for r in rows if r[-1] == "1"]
            if (best_rows[-1] if best_rows else None) != best_episode:
                corrupt.append(f"best.pt holds evaluation {best_episode}, evaluations.csv's last best is "
                               f"{best_rows[-1] if best_rows else None}")
    for p in sorted(run.glob("eval-*.json")):  # a sweep trial's tests
        try:
            json.loads(p.read_text())
        except (OSError, ValueError) as exc:
            corrupt.append(f"{p.name}: does not parse ({exc})")
    temps = sorted(p.name for p in run.iterdir() if is_temp(p.name))
    replays = sorted(p.name for p in run.glob("checkpoint-replay-*.npz"))
    if final:
        if temps:
            corrupt.append(f"temp files left after the last resume: {temps}")
        if len(replays) != 1:
            corrupt.append(f"{len(replays)} replay files after the last resume")
        if (run / ".best-previous.pt").exists():
            corrupt.append(".best-previous.pt left after the last checkpoint")
    elif temps:
        notes.append(f"temp file left by the kill: {', '.join(t.split('.')[1] for t in temps)}")
    return out


def lock_held(path: Path) -> bool:
    """Whether some process holds the flock on ``path`` (a run's .train.lock, a trial's .trial.lock)."""
    import fcntl

    if not path.exists():
        return False
    with open(path, "a") as fh:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            return True
        fcntl.flock(fh, fcntl.LOCK_UN)
    return False


# --------------------------------------------------------------------------- comparing with a reference
def same_state(a: Any, b: Any, where: str = "") -> str | None:
    """None when ``a`` and ``b`` (nested dicts/lists of tensors, arrays, numbers) are bit-identical,
    else the first path where they differ."""
    import numpy as np
    import torch

    if isinstance(a, torch.Tensor) or isinstance(b, torch.Tensor):
        ok = isinstance(a, torch.Tensor) and isinstance(b, torch.Tensor) and a.dtype == b.dtype and \
            a.shape == b.shape and torch.equal(a, b)
        return None if ok else where or "."
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return None if np.array_equal(np.asarray(a), np.asarray(b)) else where or "."
    if isinstance(a, dict) and isinstance(b, dict):
        if a.keys() != b.keys():
            return f"{where} keys"
        return next((d for k in a if (d := same_state(a[k], b[k], f"{where}/{k}")) is not None), None)
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        if len(a) != len(b):
            return f"{where} length"
        return next((d for i, (x, y) in enumerate(zip(a, b)) if (d := same_state(x, y, f"{where}[{i}]")) is not None),
                    None)
    return None if a == b else where or "."


def compare_runs(run: Path, ref: Path, upto: int | None = None) -> str | None:
    """None when ``run`` ended as the uninterrupted ``ref`` did, else what differs. ``upto``: only
    metrics rows 1..upto (a run whose handled signal dropped a partial episode's transitions)."""
    import torch

    def metrics(folder):
        return [r[:-1] for r in _read_csv(folder / "metrics.csv")]  # wall_time aside

    a, b = metrics(run), metrics(ref)
    if upto is not None:
        first = next((i for i, (x, y) in enumerate(zip(a[: upto + 1], b[: upto + 1])) if x != y), None)
        return None if first is None else f"metrics.csv differs from episode {first}"
    if a != b:
        first = next((i for i, (x, y) in enumerate(zip(a, b)) if x != y), min(len(a), len(b)))
        return f"metrics.csv differs from episode {first} ({len(a) - 1} vs {len(b) - 1} rows)"
    if (run / "evaluations.csv").read_bytes() != (ref / "evaluations.csv").read_bytes():
        return "evaluations.csv differs"
    x, y = (torch.load(p / "checkpoint.pt", weights_only=True) for p in (run, ref))
    diff = same_state(x["agent"], y["agent"], "agent")
    if diff is None:
        diff = same_state({k: v for k, v in x["progress"].items() if k != "wall_time"},
                          {k: v for k, v in y["progress"].items() if k != "wall_time"}, "progress")
    if diff is None and x["env_rng"] != y["env_rng"]:
        diff = "env_rng"
    if diff is None:
        bx, by = (torch.load(p / "best.pt", weights_only=True) for p in (run, ref))
        diff = same_state(bx["actor"], by["actor"], "best.pt actor") or same_state(bx["eval"], by["eval"], "best.pt eval")
    if diff is None:
        import numpy as np

        with np.load(run / x["replay_file"]) as p, np.load(ref / y["replay_file"]) as q:
            diff = next((f"replay {k}" for k in p.files if k != "replay_id" and not np.array_equal(p[k], q[k])), None)
    return None if diff is None else f"final checkpoint differs at {diff}"


# --------------------------------------------------------------------------- one process, one kill
def descendants(pid: int) -> set[int]:
    """The processes below ``pid`` now (from /proc), so those of a killed tree can be waited for."""
    children: dict[int, list[int]] = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/stat") as f:
                    ppid = int(f.read().rsplit(")", 1)[1].split()[1])
            except (OSError, ValueError, IndexError):
                continue
            children.setdefault(ppid, []).append(int(entry))
    out, todo = set(), [pid]
    while todo:
        for c in children.get(todo.pop(), []):
            if c not in out:
                out.add(c)
                todo.append(c)
    return out


def alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def _default_signals() -> None:
    """In the child before exec: SIGINT and SIGTERM at their defaults, as from a terminal, even
    when the campaign itself runs in the background (a non-interactive shell's ``cmd &`` ignores
    SIGINT, a child inherits that, and a SIGINT before the trainer's handler would be lost)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


class Child:
    """A ``python -m uavsim`` subprocess of the campaign, with the in-save hook when asked; its
    output in ``WORK/logs/NNNN.log``."""

    count = 0

    def __init__(self, argv: list[str], work: Path, pause_pattern: str | None = None) -> None:
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        Child.count += 1
        (work / "logs").mkdir(exist_ok=True)
        self.log_path = work / "logs" / f"{Child.count:04d}.log"
        self.markers = None
        if pause_pattern:
            hook = work / "hook"
            hook.mkdir(exist_ok=True)
            (hook / "sitecustomize.py").write_text(HOOK)
            self.markers = Path(tempfile.mkdtemp(prefix="markers-", dir=work))
            env.update(PYTHONPATH=os.pathsep.join(filter(None, [str(hook), env.get("PYTHONPATH")])),
                       FI_PAUSE_PATTERN=pause_pattern, FI_PAUSE_S=str(PAUSE_S), FI_MARKER_DIR=str(self.markers))
        self.started = time.monotonic()
        with open(self.log_path, "w") as log:
            log.write(f"$ uavsim {' '.join(argv)}{'  (pausing ' + pause_pattern + ')' if pause_pattern else ''}\n")
            log.flush()
            self.proc = subprocess.Popen([sys.executable, "-m", "uavsim", *argv], cwd=ROOT, stdout=log, stderr=log,
                                         stdin=subprocess.DEVNULL, env=env, start_new_session=True,
                                         preexec_fn=_default_signals)

    def output(self) -> str:
        return self.log_path.read_text(errors="replace")

    def wait_for(self, ready: Callable[[], bool], timeout: float, poll: float = 0.02) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end and self.proc.poll() is None:
            if ready():
                return True
            time.sleep(poll)
        return False

    def marker(self, phase: str, n: int) -> bool:
        return self.markers is not None and any(m.endswith(f"-{n}-{phase}") for m in os.listdir(self.markers))


def finish(child: Child, timeout: float) -> int | str:
    """The child's exit code, or "timeout" (then it is SIGKILLed: a stuck run)."""
    try:
        return child.proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        child.proc.kill()
        child.proc.wait()
        return "timeout"


def lock_text(lock: Path) -> str:
    try:
        return lock.read_text(errors="replace")
    except OSError:
        return ""


def holds_lock(lock: Path, pid: int | None = None, stale: str = "") -> Callable[[], bool]:
    """Whether the lock file names ``pid`` (or, with None, a live process other than the one in
    ``stale``, what it said before the child started: a SIGKILLed holder's text stays). Read,
    never flock'd: a probe holding the lock for a moment would make the trainer refuse to start."""
    def ready() -> bool:
        text = lock_text(lock)
        if pid is not None:
            return f'"pid": {pid}' in text
        if text == stale or '"pid": ' not in text:
            return False
        with contextlib.suppress(ValueError, KeyError):
            return alive(int(json.loads(text)["pid"]))
        return False
    return ready


def send(child: Child, sig: str, rng: random.Random, group: bool = False) -> list[int]:
    """Send ``sig`` ("SIGINT2": SIGINT, then a second one 0-0.5 s later) to the child (its whole
    process group with ``group``, as Ctrl-C in a terminal does); the tree's pids before the kill."""
    tree = descendants(child.proc.pid)
    name = "SIGINT" if sig == "SIGINT2" else sig
    target = (lambda s: os.killpg(child.proc.pid, s)) if group else child.proc.send_signal
    with contextlib.suppress(ProcessLookupError):
        target(getattr(signal, name))
        if sig == "SIGINT2":
            time.sleep(rng.uniform(0.0, 0.5))
            target(signal.SIGINT)
    return sorted(tree)


TREE_TIMEOUT_S = 120.0
"""How long the processes below a killed child may live on before they count as stuck. After a
SIGKILL of a sweep's driver, Ray's DashboardAgent and RuntimeEnvAgent notice their raylet is
gone only about 60 s later (measured here: they exit by themselves 62 s after the kill); they
hold no run folder's lock, and a resumed sweep starts a Ray of its own meanwhile."""


def reap(child: Child, tree: list[int], exit_timeout: float) -> tuple[int, list[str], list[str], float]:
    """Wait for the child and its tree; (rc, stuck problems, notes, seconds the tree outlived the
    child). The child still running ``exit_timeout`` after the signal, or a process of its tree
    still alive ``TREE_TIMEOUT_S`` after it ended, is stuck: SIGKILLed by its pid."""
    stuck, notes = [], []
    try:
        rc = child.proc.wait(timeout=exit_timeout)
    except subprocess.TimeoutExpired:
        stuck.append(f"pid {child.proc.pid} did not exit within {exit_timeout:.0f} s of the signal")
        child.proc.kill()
        rc = child.proc.wait()
    t0 = time.monotonic()
    while time.monotonic() < t0 + TREE_TIMEOUT_S and any(alive(p) for p in tree):
        time.sleep(0.2)
    linger = time.monotonic() - t0
    left = [p for p in tree if alive(p)]
    if left:
        stuck.append(f"processes of the killed tree still alive {TREE_TIMEOUT_S:.0f} s later: {left}")
        for p in left:
            with contextlib.suppress(ProcessLookupError):
                os.kill(p, signal.SIGKILL)
    elif tree:
        notes.append(f"its {len(tree)} child processes ended {linger:.0f} s after it")
    return rc, stuck, notes, linger


# --------------------------------------------------------------------------- a campaign run
class Tally:
    def __init__(self) -> None:
        self.rows: list[dict[str, Any]] = []
        self.kills: list[dict[str, Any]] = []

    def problems(self) -> list[str]:
        return [p for r in self.rows for p in r["problems"]]


def choose_kill(rng: random.Random, signals: Sequence[str], modes: Sequence[tuple[str, float]]) -> dict[str, Any]:
    names, weights = zip(*modes)
    mode = rng.choices(names, weights)[0]
    kill = {"signal": rng.choice(list(signals)), "mode": mode}
    if mode == "in-save":
        target = rng.choice(SAVED_FILES)
        kill.update(target=target, phase=rng.choice(["pre", "post"]), n=1 if target in RARE else rng.randint(1, 3))
    elif mode == "random":
        kill["delay"] = rng.uniform(0.1, 3.0)
    elif mode == "startup":
        kill["delay"] = rng.uniform(0.3, 4.0)
    else:  # temp-file: the n-th temp file seen (the first of a resume is metrics.csv's rewrite)
        kill["n"] = rng.randint(1, 4)
    return kill


def kill_round(child: Child, kill: dict[str, Any], lock: Path, watch: Path, rng: random.Random,
               group: bool = False, stale_lock: str | None = None) -> tuple[bool, str, list[int]]:
    """Time and send one kill; (sent, how it was timed, the tree's pids). The lock is the child's
    own (its pid in it) unless ``stale_lock`` is given: then any live holder but that text's."""
    mode = kill["mode"]
    if mode == "startup":
        child.wait_for(lambda: time.monotonic() - child.started >= kill["delay"], 300)
        when = f"{kill['delay']:.1f} s after the start"
    elif mode == "random":
        if not child.wait_for(holds_lock(lock, None if stale_lock is not None else child.proc.pid,
                                         stale_lock or ""), 300):
            return False, "ended before taking the lock", []
        t0 = time.monotonic()
        child.wait_for(lambda: time.monotonic() - t0 >= kill["delay"], 300)
        when = f"{kill['delay']:.1f} s after taking the lock"
    elif mode == "in-save":
        if not child.wait_for(lambda: child.marker(kill["phase"], kill["n"]), 300, poll=0.005):
            return False, f"no {kill['target']} save #{kill['n']} before the run ended", []
        time.sleep(rng.uniform(0.0, PAUSE_S * 0.6))
        when = (f"in save #{kill['n']} of {kill['target']}, "
                f"{'before its rename' if kill['phase'] == 'pre' else 'after its rename'}")
    else:  # "temp-file": the instant the n-th temp file of the atomic writer shows
        seen: list[str] = []  # in the order they appeared
        stale = {e.name for e in os.scandir(watch) if is_temp(e.name)} if watch.is_dir() else set()

        def temp() -> bool:
            with contextlib.suppress(OSError):
                seen.extend(sorted(e.name for e in os.scandir(watch)
                                   if is_temp(e.name) and e.name not in stale and e.name not in seen))
            return len(seen) >= kill["n"]
        if not child.wait_for(temp, 300, poll=0.001):
            return False, f"fewer than {kill['n']} temp files seen before the run ended", []
        when = f"as temp file #{kill['n']} appeared ({seen[kill['n'] - 1].split('.')[1]})"
    if child.proc.poll() is not None:
        return False, f"ended by itself before the kill ({when})", []
    return True, when, send(child, kill["signal"], rng, group)


def print_kill(name: str, k: int, kill: dict[str, Any], when: str, rc: int, state: dict[str, Any]) -> None:
    notes = "; ".join(state["notes"])
    print(f"    {name} #{k}: {kill['signal']} {when} -> rc {rc}; {state['rows']} rows, checkpoint at "
          f"{state['checkpoint_episode']}, {state['lost']} to redo{'; ' + notes if notes else ''}", flush=True)


def expected_rc(sig: str, handled: bool) -> set[int]:
    if sig == "SIGKILL":
        return {-signal.SIGKILL}
    if sig == "SIGTERM":
        return {143} if handled else {143, -signal.SIGTERM}
    return {130} if handled else {130, -signal.SIGINT, 1}  # SIGINT / SIGINT2


def campaign_train_run(name: str, work: Path, seed: int, episodes: int, kills: int, signals: Sequence[str],
                       rng: random.Random, tally: Tally, modes: Sequence[tuple[str, float]]) -> dict[str, Any]:
    """Kill one ``uavsim train`` run ``kills`` times (or until it finishes), then resume it to its budget."""
    run = work / name
    row: dict[str, Any] = {"name": name, "seed": seed, "signals": {}, "modes": {}, "problems": [], "kills": 0,
                           "max_lost": 0, "in_save": 0, "temp_left": 0, "handled_saves": []}
    first = ["train", "--out", str(run), "--episodes", str(episodes), "--seed", str(seed), *TINY_RUN]
    resume = ["train", "--resume", str(run), "--no-progress", "--no-tensorboard"]
    for k in range(1, kills + 1):
        kill = choose_kill(rng, signals, modes)
        argv = resume if (run / "checkpoint.pt").exists() else first
        child = Child(argv, work, kill.get("target") if kill["mode"] == "in-save" else None)
        sent, when, tree = kill_round(child, kill, run / ".train.lock", run, rng)
        if not sent:
            rc = finish(child, 600)
            tally.kills.append({"run": name, **kill, "sent": False, "when": when, "rc": rc})
            if rc == 0:
                break
            row["problems"].append(f"{name} round {k}{' (stuck)' if rc == 'timeout' else ''}: ended {rc} "
                                   f"without a kill (see {child.log_path})")
            continue
        rc, stuck, notes, linger = reap(child, tree, 120)
        row["linger"] = max(row.get("linger", 0.0), linger if tree else 0.0)
        # handled by the trainer: it saved and said so; a second SIGINT may cut that save short
        handled = re.search(r"^interrupted: \d+ episodes", child.output(), re.M) is not None \
            and kill["signal"] != "SIGINT2"
        row["kills"] += 1
        row["signals"][kill["signal"]] = row["signals"].get(kill["signal"], 0) + 1
        row["modes"][kill["mode"]] = row["modes"].get(kill["mode"], 0) + 1
        row["in_save"] += kill["mode"] == "in-save"
        row["problems"] += [f"{name} round {k} (stuck): {m}" for m in stuck]
        if rc not in expected_rc(kill["signal"], handled):
            row["problems"].append(f"{name} round {k}: {kill['signal']} {when} gave exit code {rc}")
        if lock_held(run / ".train.lock"):
            row["problems"].append(f"{name} round {k} (stuck): .train.lock still held after the process ended")
        window = 0 if handled else CHECKPOINT_EVERY
        state = check_run_files(run, window=window)
        row["problems"] += [f"{name} round {k} (corrupt): {m}" for m in state["corrupt"]]
        if state["lost_problem"]:
            row["problems"].append(f"{name} round {k} (lost): {state['lost_problem']}")
        row["max_lost"] = max(row["max_lost"], state["lost"] or 0)
        row["temp_left"] += any("temp file" in n for n in state["notes"])
        if (handled or (rc == 130 and kill["signal"] == "SIGINT2")) and state["checkpoint_episode"] is not None:
            row["handled_saves"].append(state["checkpoint_episode"])  # a partial episode's learning may be kept
        tally.kills.append({"run": name, **kill, "sent": True, "when": when, "rc": rc, "rows": state["rows"],
                            "checkpoint": state["checkpoint_episode"], "lost": state["lost"],
                            "notes": state["notes"] + notes})
        print_kill(name, k, kill, when, rc, state)
        if state["rows"] == episodes and state["checkpoint_episode"] == episodes:
            break  # finished: further kills would only hit a resume that has nothing to do
    child = Child(resume if (run / "checkpoint.pt").exists() else first, work)
    rc = finish(child, 600)
    if rc != 0:
        row["problems"].append(f"{name} (stuck): the last resume to the budget ended {rc} (see {child.log_path})")
    state = check_run_files(run, final=True)
    row["problems"] += [f"{name} final (corrupt): {m}" for m in state["corrupt"]]
    if state["rows"] != episodes:
        row["problems"].append(f"{name} final: {state['rows']} of {episodes} episodes")
    row["episodes"] = state["rows"]
    return row


def run_reference(name: str, work: Path, seed: int, episodes: int) -> Path:
    ref = work / name
    child = Child(["train", "--out", str(ref), "--episodes", str(episodes), "--seed", str(seed), *TINY_RUN], work)
    rc = child.proc.wait(timeout=900)
    if rc != 0:
        raise RuntimeError(f"the reference run {ref} exited {rc}")
    return ref


# --------------------------------------------------------------------------- the sweep
SWEEP_EPISODES = 12


def sweep_spec(seed: int) -> dict[str, Any]:
    return {"name": "fi-sweep", "episodes": SWEEP_EPISODES, "checkpoint_every": CHECKPOINT_EVERY,
            "base": {"scenario": "simple", "seed": seed, "algo": "mptd3", "env": {"max_steps": 100},
                     "agent": {"learning_starts": 300, "batch_size": 32, "hidden_sizes": [32, 32]}},
            "evaluate": {"scenarios": ["simple"], "episodes": 2},
            "resources": {"cpus_per_trial": 1, "max_concurrent": 1}, "tensorboard": False}


def campaign_sweep(work: Path, seed: int, kills: int, rng: random.Random, tally: Tally) -> dict[str, Any]:
    """Kill a one-trial ``uavsim sweep`` (the driver; SIGINT to its process group, as Ctrl-C)
    ``kills`` times, resume it with ``--resume``, check the trial's run folder each time."""
    root = work / "sweeps"
    spec_file = work / "fi-sweep.json"
    spec_file.write_text(json.dumps(sweep_spec(seed), indent=2))
    folder = root / "fi-sweep"
    trial = folder / "mptd3-s0"
    row: dict[str, Any] = {"name": "sweep (1 trial)", "seed": seed, "signals": {}, "modes": {}, "problems": [],
                           "kills": 0, "max_lost": 0, "in_save": 0, "temp_left": 0, "handled_saves": []}
    first = ["sweep", str(spec_file), "--root", str(root), "--num-cpus", "1", "--quiet"]
    resume = ["sweep", "--resume", str(folder), "--num-cpus", "1", "--quiet"]
    modes = (("random", 0.45), ("startup", 0.2), ("in-save", 0.2), ("temp-file", 0.15))
    for k in range(1, kills + 1):
        kill = choose_kill(rng, ("SIGKILL", "SIGTERM", "SIGINT"), modes)
        if kill["mode"] == "startup":
            kill["delay"] = rng.uniform(1.0, 12.0)  # Ray and Tune take seconds to start
        if kill["mode"] == "in-save" and kill["target"] in ("config.json", "metrics.csv", ".best-previous.pt",
                                                             "best.pt", "evaluations.csv"):
            kill.update(target="checkpoint.pt", n=rng.randint(1, 3))  # a trial has no evaluations during training
        argv = resume if (folder / "sweep.json").exists() else first
        stale = lock_text(trial / ".train.lock")
        child = Child(argv, work, kill.get("target") if kill["mode"] == "in-save" else None)
        trial.mkdir(parents=True, exist_ok=True)
        sent, when, tree = kill_round(child, kill, trial / ".train.lock", trial, rng,
                                      group=kill["signal"] == "SIGINT", stale_lock=stale)
        if not sent:
            rc = finish(child, 900)
            tally.kills.append({"run": "sweep", **kill, "sent": False, "when": when, "rc": rc})
            if rc != 0:
                row["problems"].append(f"sweep round {k}{' (stuck)' if rc == 'timeout' else ''}: ended {rc} "
                                       f"without a kill (see {child.log_path})")
            break
        rc, stuck, notes, linger = reap(child, tree, 120)
        row["linger"] = max(row.get("linger", 0.0), linger if tree else 0.0)
        row["kills"] += 1
        row["signals"][kill["signal"]] = row["signals"].get(kill["signal"], 0) + 1
        row["modes"][kill["mode"]] = row["modes"].get(kill["mode"], 0) + 1
        row["in_save"] += kill["mode"] == "in-save"
        row["problems"] += [f"sweep round {k} (stuck): {m}" for m in stuck]
        for lock in (".train.lock", ".trial.lock"):
            if lock_held(trial / lock):
                row["problems"].append(f"sweep round {k} (stuck): {lock} still held after the tree ended")
        state = check_run_files(trial, eval_every=None, window=CHECKPOINT_EVERY)
        for name in ("sweep.json", "launch.json", "summary.csv"):
            with contextlib.suppress(FileNotFoundError):
                text = (folder / name).read_text()
                try:
                    json.loads(text) if name.endswith(".json") else list(csv.reader(text.splitlines()))
                except ValueError as exc:
                    state["corrupt"].append(f"{name}: does not parse ({exc})")
        row["problems"] += [f"sweep round {k} (corrupt): {m}" for m in state["corrupt"]]
        if state["lost_problem"]:
            row["problems"].append(f"sweep round {k} (lost): {state['lost_problem']}")
        row["max_lost"] = max(row["max_lost"], state["lost"] or 0)
        row["temp_left"] += any("temp file" in n for n in state["notes"])
        tally.kills.append({"run": "sweep", **kill, "sent": True, "when": when, "rc": rc, "rows": state["rows"],
                            "checkpoint": state["checkpoint_episode"], "lost": state["lost"],
                            "notes": state["notes"] + notes})
        print_kill("sweep", k, kill, when, rc, state)
    rc = finish(Child(resume if (folder / "sweep.json").exists() else first, work), 900)
    if rc != 0:
        row["problems"].append(f"sweep (stuck): the last resume ended {rc}")
    state = check_run_files(trial, eval_every=None, final=True)
    row["problems"] += [f"sweep final (corrupt): {m}" for m in state["corrupt"]]
    if state["rows"] != SWEEP_EPISODES:
        row["problems"].append(f"sweep final: {state['rows']} of {SWEEP_EPISODES} episodes")
    summary = (folder / "summary.md").read_text() if (folder / "summary.md").exists() else ""
    if "1 of 1" not in summary and "1/1" not in summary:
        row["notes"] = "summary does not say 1 of 1 done"
    if not list(trial.glob("eval-*.json")):
        row["problems"].append("sweep final: the trial's test result is missing")
    row["episodes"] = state["rows"]
    return row


# --------------------------------------------------------------------------- the campaign
TRAIN_MODES = (("random", 0.3), ("startup", 0.1), ("in-save", 0.45), ("temp-file", 0.15))


def campaign_main(argv: list[str]) -> int:
    p = argparse.ArgumentParser(prog="fault_inject.py campaign", description="the kill campaign (see the module)")
    p.add_argument("--kills", type=int, default=104, help="kills in all, at least (default 104)")
    p.add_argument("--per-run", type=int, default=14, help="kills per training run at most (default 14)")
    p.add_argument("--episodes", type=int, default=40, help="episodes of each training run (default 40)")
    p.add_argument("--sweep-kills", type=int, default=8, help="kills of the sweep (default 8; 0: no sweep)")
    p.add_argument("--seed", type=int, default=0, help="seed of the kill schedule (default 0)")
    p.add_argument("--out", default=None, help="work folder (default a temporary one, removed after a PASS)")
    args = p.parse_args(argv)
    import torch

    torch.set_num_threads(1)
    rng = random.Random(args.seed)
    work = Path(args.out).resolve() if args.out else Path(tempfile.mkdtemp(prefix="fault-campaign-"))
    work.mkdir(parents=True, exist_ok=True)
    started, cpu0 = time.monotonic(), os.times()
    print(f"kill campaign: >= {args.kills} kills, seed {args.seed}, work folder {work}; {os.cpu_count()} CPUs, "
          f"load average {os.getloadavg()[0]:.2f}", flush=True)
    tally = Tally()
    if args.sweep_kills:
        tally.rows.append(campaign_sweep(work, 0, args.sweep_kills, rng, tally))
        print(f"  sweep: {tally.rows[-1]['kills']} kills", flush=True)
    # SIGKILL-only runs (seed 10, one reference) and mixed-signal runs (seed 11), alternately
    kinds = [("kill", 10, ("SIGKILL",)), ("mixed", 11, ("SIGKILL", "SIGTERM", "SIGINT", "SIGINT2"))]
    refs = {}
    n = 0
    while sum(r["kills"] for r in tally.rows) < args.kills:
        kind, seed, signals = kinds[n % 2]
        n += 1
        left = args.kills - sum(r["kills"] for r in tally.rows)
        name = f"{kind}-{n}"
        row = campaign_train_run(name, work, seed, args.episodes, min(args.per_run, max(left, 1)), signals, rng,
                                 tally, TRAIN_MODES)
        row["kind"] = kind
        if seed not in refs:
            refs[seed] = run_reference(f"reference-s{seed}", work, seed, args.episodes)
        if kind == "kill":
            diff = compare_runs(work / name, refs[seed])
            row["reference"] = "bit-identical" if diff is None else diff
            if diff is not None:
                row["problems"].append(f"{name}: differs from the uninterrupted run: {diff}")
        else:
            upto = min(row["handled_saves"]) if row["handled_saves"] else None
            diff = compare_runs(work / name, refs[seed], upto=upto)
            if upto is None and diff is None:
                row["reference"] = "bit-identical (no handled signal mid-episode)"
            else:
                row["reference"] = (f"identical through episode {upto} (first handled-signal save)" if diff is None
                                    else diff)
            if diff is not None:
                row["problems"].append(f"{name}: differs from the uninterrupted run before its first handled "
                                       f"signal: {diff}")
        tally.rows.append(row)
        print(f"  {name}: {row['kills']} kills, {len(row['problems'])} problems", flush=True)
    cpu = os.times()
    print_table(tally, time.monotonic() - started,
                (cpu.user + cpu.system + cpu.children_user + cpu.children_system)
                - (cpu0.user + cpu0.system + cpu0.children_user + cpu0.children_system))
    problems = tally.problems()
    return _verdict(problems, work, keep=bool(args.out))


def classify(problems: list[str], kind: str) -> int:
    return sum(f"({kind})" in m for m in problems)


def print_table(tally: Tally, wall: float, cpu: float) -> None:
    def fmt(d: dict[str, int]) -> str:
        return " ".join(f"{k} {v}" for k, v in sorted(d.items())) or "-"

    print("\n| run | kills: signals | kills: timing | completed | stuck | corrupt | lost beyond window (max lost) "
          "| child processes outliving the killed one (longest) | vs. uninterrupted run |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r in tally.rows:
        print(f"| {r['name']} | {fmt(r['signals'])} | {fmt(r['modes'])} | {r.get('episodes', '?')} eps | "
              f"{classify(r['problems'], 'stuck')} | {classify(r['problems'], 'corrupt')} | "
              f"{classify(r['problems'], 'lost')} ({r['max_lost']}) | "
              f"{'%.0f s' % r['linger'] if r.get('linger') else 'none'} | {r.get('reference', 'not compared')} |")
    sent = [k for k in tally.kills if k["sent"]]
    signals: dict[str, int] = {}
    for k in sent:
        signals[k["signal"]] = signals.get(k["signal"], 0) + 1
    problems = tally.problems()
    print(f"| **all** | {len(sent)} kills: {fmt(signals)} | {sum(r['in_save'] for r in tally.rows)} inside a save "
          f"({sum(r['temp_left'] for r in tally.rows)} left a temp file) | "
          f"{sum(1 for r in tally.rows if not any('final' in m or 'stuck' in m for m in r['problems']))}/"
          f"{len(tally.rows)} runs | {classify(problems, 'stuck')} | {classify(problems, 'corrupt')} | "
          f"{classify(problems, 'lost')} | | |")
    print(f"\n{len(sent)} kills sent ({len(tally.kills) - len(sent)} rounds ended before their kill), "
          f"{wall:.0f} s wall, {cpu:.0f} s CPU (this process and its children)")
    targets: dict[str, int] = {}
    for k in sent:
        if k["mode"] == "in-save":
            key = f"{k['target']} {'before' if k['phase'] == 'pre' else 'after'} rename"
            targets[key] = targets.get(key, 0) + 1
    print("in-save kills by file: " + ", ".join(f"{k} {v}" for k, v in sorted(targets.items())))



def _verdict(problems: list[str], work: Path, *, keep: bool) -> int:
    """Print each problem and PASS/FAIL; remove the work folder after a pass unless asked to keep it."""
    for m in problems:
        print(f"PROBLEM: {m}")
    print("PASS" if not problems else "FAIL")
    if not keep and not problems:
        shutil.rmtree(work, ignore_errors=True)
    elif problems:
        print(f"work folder kept: {work}")
    return 0 if not problems else 1

if __name__ == "__main__":
    sys.exit(campaign_main(sys.argv[2:]) if sys.argv[1:2] == ["campaign"] else main())
