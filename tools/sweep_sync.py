"""Keep a long sweep's live folder outside the checkout, and bring its finished trials back in.

A multi-hour sweep (the multi-seed study: twelve 2000-episode trials, two at a time, each 1.3-2.5 h
of a core) can outlive the shell or the machine it started on, and a work tree laid anew loses
whatever ran inside it.
So the live sweep folder (replay pools, TensorBoard, Tune state) lives elsewhere, e.g.
``~/study/study``, and only what a result needs is committed under ``runs/sweeps/NAME``:

    python tools/sweep_sync.py start   runs/sweeps/study ~/study/study   # seed it, run what is unfinished
    python tools/sweep_sync.py collect runs/sweeps/study ~/study/study   # finished trials -> the checkout
    python tools/sweep_sync.py status  runs/sweeps/study ~/study/study
    python tools/sweep_sync.py record  runs/sweeps/study ~/study/study   # before a stop: trials in flight -> study-inflight/
    python tools/sweep_sync.py retrace runs/sweeps/study-inflight ~/study/study   # started over: same rows?

``start`` copies the committed folder to the live one when that is missing (a fresh machine:
finished trials come back as finished; unfinished ones start over, since their replay is not
committed), then launches ``uavsim sweep --resume LIVE --only <unfinished trials>`` in the
background (nohup, its own session, log in LIVE/../sweep.log), in the sweep file's order, as
many at a time as there are cores. It refuses while a sweep already runs on LIVE.

``collect`` copies each *finished* trial's config.json, metrics.csv, checkpoint.pt and
eval-*.json (never replay files or tb/) into the checkout folder and rewrites its summary.csv /
summary.md there; it prints the ``git add`` line to commit them.

``record`` (before stopping work on a machine that may not come back) copies each trial in
flight's config.json and metrics.csv to ``runs/sweeps/NAME-inflight/`` with a README; if the
machine is new and the trials start over, ``retrace RECORD LIVE`` checks that they retrace the
record row for row (every column but the clock), which is the same-seed-same-result promise
held across machines.
"""
from __future__ import annotations

import argparse
import csv
import json
import os
import shutil
import subprocess
import sys
import time
from collections.abc import Sequence
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from uavsim.app.sweep.model import SPEC_FILE  # noqa: E402
from uavsim.app.sweep.spec import load_sweep  # noqa: E402
from uavsim.app.sweep.summary import trial_finished, write_summary  # noqa: E402

SWEEP_FILES = (SPEC_FILE, "launch.json")
TRIAL_FILES = ("config.json", "metrics.csv", "checkpoint.pt")


def trial_state(folder: Path) -> dict[str, str]:
    """trial -> "done" / "partial" (a run folder with episodes) / "absent", in the sweep's order."""
    sweep = load_sweep(folder / SPEC_FILE)
    out = {}
    for t in sweep.trials:
        run_dir = folder / t.name
        if trial_finished(run_dir, sweep):
            out[t.name] = "done"
        elif (run_dir / "metrics.csv").exists():
            out[t.name] = "partial"
        else:
            out[t.name] = "absent"
    return out


def sweep_running(live: Path) -> list[str]:
    """Command lines of uavsim sweep processes working on ``live``."""
    found = []
    for proc in Path("/proc").glob("[0-9]*"):
        try:
            argv = (proc / "cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        args = [a.decode(errors="replace") for a in argv if a]
        if "sweep" in args and any(a.endswith("uavsim") or a.endswith("uavsim/__main__.py") or a == "uavsim"
                                   for a in args[:3]):
            if any(Path(a).expanduser().resolve() == live.resolve() for a in args + _fresh_dirs(args)
                   if a.startswith(("/", ".", "~"))):
                found.append(" ".join(args))
    return found


def _fresh_dirs(args: list[str]) -> list[str]:
    """The folder a fresh ``uavsim sweep SWEEP.json [--root R]`` works in: R/NAME, NAME the file's
    ``name`` (R default runs/sweeps, relative to where it was started: taken as the checkout)."""
    files = [a for a in args if a.endswith(".json")]
    if not files or "--resume" in args:
        return []
    root = Path(args[args.index("--root") + 1] if "--root" in args[:-1] else "runs/sweeps").expanduser()
    try:  # ROOT / an absolute path is that path
        name = json.loads((ROOT / Path(files[0]).expanduser()).read_text())["name"]
    except (OSError, ValueError, KeyError, TypeError):
        return []
    return [str(ROOT / root / name)]


def start(committed: Path, live: Path, dry_run: bool = False, priority: int | None = -5) -> int:
    if not live.exists():
        print(f"{live}: missing; seeding it from {committed}")
        shutil.copytree(committed, live)
    if (running := sweep_running(live)):
        print(f"a sweep already runs on {live}:\n  " + "\n  ".join(running), file=sys.stderr)
        return 1
    state = trial_state(live)
    todo = [name for name, s in state.items() if s != "done"]
    if not todo:
        print(f"{live}: every trial is finished; run `collect`")
        return 0
    uavsim = Path(sys.executable).with_name("uavsim")
    cmd = [str(uavsim if uavsim.exists() else "uavsim"), "sweep", "--resume", str(live), "--only", *todo, "--quiet"]
    log = live.parent / "sweep.log"
    print(f"{len(todo)} trials to run ({', '.join(todo)}); log: {log}\n  " + " ".join(cmd))
    if dry_run:
        return 0
    with log.open("a") as fh:
        proc = subprocess.Popen(cmd, stdout=fh, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                start_new_session=True, cwd=ROOT)
    if priority is not None:
        print(group_priority(proc.pid, priority))
    return 0


def group_priority(pid: int, nice: int) -> str:
    """Give the session of ``pid`` (the sweep and every trial it starts) the nice value ``nice`` as a
    scheduling group. Where the kernel groups processes by session (autogroup), the CPU is shared
    between groups before nice values count, so this, not ``renice``, keeps other shells' work from
    taking a trial's core (docs/SWEEPS.md). Returns what it did, or why it could not."""
    path = Path(f"/proc/{pid}/autogroup")
    if not path.exists():
        return f"scheduling group: not changed ({path} missing: no autogroup on this kernel; nice values apply as usual)"
    try:
        path.write_text(f"{nice}\n")
    except OSError as exc:
        return f"scheduling group: not changed ({path}: {exc.strerror}; a negative value needs root or CAP_SYS_NICE)"
    shown = path.read_text().strip()
    if not shown:  # some sandboxes let the write through but read the file back empty
        return f"scheduling group of the sweep's session: nice {nice} (the kernel shows nothing in {path})"
    return f"scheduling group of the sweep's session: {shown}"


def collect(committed: Path, live: Path) -> int:
    committed.mkdir(parents=True, exist_ok=True)
    for name in SWEEP_FILES:
        if (live / name).exists():
            shutil.copy2(live / name, committed / name)
    added = []
    for name, s in trial_state(live).items():
        if s != "done":
            continue
        src, dst = live / name, committed / name
        dst.mkdir(exist_ok=True)
        files = [src / f for f in TRIAL_FILES] + sorted(src.glob("eval-*.json"))
        for f in files:
            content = portable_eval(f) if f.name.startswith("eval-") else f.read_bytes()
            if not (dst / f.name).exists() or (dst / f.name).read_bytes() != content:
                shutil.copy2(f, dst / f.name)
                if content != f.read_bytes():
                    (dst / f.name).write_bytes(content)
                added.append(dst / f.name)
    write_summary(committed, load_sweep(committed / SPEC_FILE))
    rel = [os.path.relpath(p, ROOT) for p in added]
    print(f"{len(added)} trial files copied" + (":\n  " + "\n  ".join(rel) if rel else ""))
    print((committed / "summary.md").read_text())
    print("commit with:\n  git add " + os.path.relpath(committed, ROOT))
    return 0


def portable_eval(path: Path) -> bytes:
    """A trial's eval file as the checkout keeps it: a checkpoint named by an absolute path in the
    trial's own folder (as a sweep run by older code wrote it) becomes "checkpoint.pt", the name
    relative to the folder the file lies in, so no committed file names the machine's folders."""
    raw = path.read_bytes()
    try:
        data = json.loads(raw)
        ckpt = Path(str(data["meta"]["checkpoint"]))
    except (ValueError, KeyError, TypeError):
        return raw
    if not ckpt.is_absolute() or ckpt.parent.name != path.parent.name:
        return raw
    data["meta"]["checkpoint"] = ckpt.name
    return (json.dumps(data, indent=2) + "\n").encode()


WINDOW_S = 600.0
"""Seconds of training clock over which ``status`` measures a partial trial's rate."""


def _steps_at(metrics: Path) -> dict[int, int]:
    with metrics.open() as f:
        return {int(r["episode"]): int(r["total_steps"]) for r in csv.DictReader(f)}


def progress(run_dir: Path, episodes: int, like: Sequence[Path] = ()) -> str:
    """Where a partial trial is, read off its metrics.csv: episode, env steps, the rate over the
    last WINDOW_S seconds of its own clock, and an ETA. ``like`` are finished runs of the same arm
    (other seeds): the ETA assumes the env steps they took from this episode to their end, on
    average. Without them it assumes the last 100 episodes' mean length, which runs early while
    the policy still changes how long an episode is."""
    with (run_dir / "metrics.csv").open() as f:
        rows = list(csv.DictReader(f))
    if not rows:
        return "no episode yet"
    last = rows[-1]
    ep, steps, t = int(last["episode"]), int(last["total_steps"]), float(last["wall_time"])
    text = f"episode {ep} of {episodes}, {steps:,} env steps"
    # a resumed run's clock goes on from its checkpoint, so the window never spans a restart's gap
    before = [r for r in rows if float(r["wall_time"]) <= t - WINDOW_S]
    if before and t > float(before[-1]["wall_time"]):
        rate = (steps - int(before[-1]["total_steps"])) / (t - float(before[-1]["wall_time"]))
        to_go = []
        for other in like:
            at = _steps_at(other / "metrics.csv")
            if ep in at and episodes in at:
                to_go.append(at[episodes] - at[ep])
        if to_go:
            left, basis = sum(to_go) / len(to_go), f"as its arm's {len(to_go)} finished seed(s) went on"
        else:
            recent = rows[-100:]
            left = (episodes - ep) * sum(int(r["steps"]) for r in recent) / len(recent)
            basis = "at the last 100 episodes' length"
        eta = left / rate if rate > 0 else float("inf")
        text += f", {rate:.0f} steps/s over the last {WINDOW_S / 60:.0f} min, about {eta / 60:.0f} min to go ({basis})"
    return text


def status(committed: Path, live: Path) -> int:
    live_state = trial_state(live) if (live / SPEC_FILE).exists() else {}
    # a sweep started outside the checkout has nothing committed yet: every trial is absent here
    here = trial_state(committed) if (committed / SPEC_FILE).exists() else {n: "absent" for n in live_state}
    sweep = load_sweep((live if live_state else committed) / SPEC_FILE)
    episodes = sweep.episodes
    arm = {t.name: t.arm or t.algo for t in sweep.trials}
    print(f"{'trial':28s} {'checkout':10s} {'live':10s}")
    for name, s in here.items():
        where = live_state.get(name, "-")
        extra = ""
        if where == "partial":  # its arm's finished seeds, wherever they are, tell the ETA
            done = [o for o in arm if o != name and arm[o] == arm.get(name)
                    and "done" in (here.get(o), live_state.get(o))]
            like = [(committed if here.get(o) == "done" else live) / o for o in done]
            extra = f"  {progress(live / name, episodes, like)}"
        print(f"{name:28s} {s:10s} {where:10s}{extra}")
    running = sweep_running(live) if live.exists() else []
    print(f"sweep process on {live}: " + ("running" if running else "none"))
    return 0


RECORD_FILES = ("config.json", "metrics.csv")
CLOCK_COLUMNS = ("wall_time",)
"""metrics.csv columns that measure the machine, not the run: ``retrace`` ignores them."""


def _shown(path: Path) -> str:
    """A path as a file in the checkout names it: relative to the checkout when inside it, from
    ``~`` when under the home folder (committed files hold no absolute paths)."""
    if path.is_absolute() and path.is_relative_to(ROOT):
        return os.path.relpath(path, ROOT)
    if path.is_absolute() and path.is_relative_to(Path.home()):
        return str(Path("~") / path.relative_to(Path.home()))
    return str(path)


def _home_relative(text: str) -> str:
    """``text`` with the home folder written ``~``: a recorded config names the code copy a trial ran from."""
    return text.replace(str(Path.home()) + os.sep, "~" + os.sep)


def record(committed: Path, live: Path, out: Path | None = None) -> int:
    """Before stopping work on a machine that may not come back: copy each partial trial's
    config.json and metrics.csv (not its checkpoint: without its replay pool it must not be resumed)
    to ``out`` (default: the committed folder's name + "-inflight"), with a README saying where each
    stood. If the trials must start over on a new machine, ``retrace`` checks the new run against it."""
    out = out or committed.with_name(committed.name + "-inflight")
    state = trial_state(live)
    partial = [n for n, s in state.items() if s == "partial"]
    if not partial:
        print(f"{live}: no trial in flight; nothing to record")
        return 0
    episodes = load_sweep(live / SPEC_FILE).episodes
    out.mkdir(parents=True, exist_ok=True)
    where = []
    for name in partial:
        (out / name).mkdir(exist_ok=True)
        for f in RECORD_FILES:
            shutil.copy2(live / name / f, out / name / f)
        config = out / name / "config.json"
        config.write_text(_home_relative(config.read_text()))
        with (live / name / "metrics.csv").open() as fh:
            rows = list(csv.DictReader(fh))
        last = f"episode {rows[-1]['episode']} of {episodes}, {int(rows[-1]['total_steps']):,} env steps" if rows else "no episode yet"
        where.append(f"- `{name}`: {last}")
    stamp = time.strftime("%H:%M UTC on %Y-%m-%d", time.gmtime())
    rel = _shown(committed)
    text = (f"# In flight at {stamp}: a record, not for resuming\n\n"
            f"Trials of `{rel}` that were running in `{_shown(live)}`, their `config.json` and `metrics.csv` as they stood:\n\n"
            + "\n".join(where) + "\n\n"
            f"Their checkpoints and replay pools stay in `{_shown(live)}` (a checkpoint without its replay must not be resumed):\n"
            f"`tools/sweep_sync.py start {rel} {_shown(live)}` resumes them from there, and starts them over if that folder is gone.\n"
            f"A trial started over should retrace this record exactly (same seed, same result):\n"
            f"`tools/sweep_sync.py retrace {_shown(out)} {_shown(live)}` compares them.\n"
            f"Delete this folder once every trial above is collected into `{rel}`.\n")
    (out / "README.md").write_text(text)
    print(f"recorded {len(partial)} trial(s) in flight in {out}:\n" + "\n".join(where))
    return 0


def compare_metrics(recorded: Path, live: Path) -> str:
    """How a trial's live metrics.csv compares with a recorded one, row by row, on every column but
    the clock's: "identical ..." over the rows both have, or the first episode and columns that differ."""
    with recorded.open() as f:
        old = list(csv.DictReader(f))
    with live.open() as f:
        new = list(csv.DictReader(f))
    n = min(len(old), len(new))
    for i in range(n):
        diff = [c for c in old[i] if c not in CLOCK_COLUMNS and old[i][c] != new[i].get(c)]
        if diff:
            return (f"DIFFERS from episode {old[i]['episode']} on ({', '.join(diff)}): recorded "
                    + ", ".join(f"{c}={old[i][c]}" for c in diff) + "; now "
                    + ", ".join(f"{c}={new[i].get(c)}" for c in diff) + f" (rows 1-{i} identical)")
    ahead = "the record is longer; the live run has not got there yet" if len(old) > n else "the live run is at or past the record's end"
    return f"identical over the {n:,} episodes both have (record {len(old):,}, live {len(new):,}; {ahead})"


def retrace(record_dir: Path, live: Path) -> int:
    """Check trials started over against a ``record`` of an earlier run of them: 0 if every one
    retraces it so far, 1 if any differs (a change of code, library or machine broke determinism)."""
    names = sorted(p.parent.name for p in record_dir.glob("*/metrics.csv"))
    if not names:
        print(f"{record_dir}: no recorded trial (no */metrics.csv)", file=sys.stderr)
        return 1
    bad = 0
    for name in names:
        if not (live / name / "metrics.csv").exists():
            print(f"{name:28s} not started in {live}")
            continue
        verdict = compare_metrics(record_dir / name / "metrics.csv", live / name / "metrics.csv")
        bad += verdict.startswith("DIFFERS")
        print(f"{name:28s} {verdict}")
    return 1 if bad else 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("action", choices=("start", "collect", "status", "record", "retrace"))
    ap.add_argument("committed", type=Path, help="the sweep folder in the checkout, e.g. runs/sweeps/study "
                    "(retrace: the record, e.g. runs/sweeps/study-inflight)")
    ap.add_argument("live", type=Path, help="the live sweep folder outside the checkout, e.g. ~/study/study")
    ap.add_argument("--dry-run", action="store_true", help="start: print the command, launch nothing")
    ap.add_argument("--priority", type=int, default=-5, metavar="NICE",
                    help="start: the sweep session's scheduling-group nice (autogroup; default -5, so work in "
                         "other shells does not slow the trials)")
    ap.add_argument("--to", type=Path, default=None, metavar="DIR",
                    help="record: where to write the record (default: COMMITTED-inflight beside it)")
    args = ap.parse_args(argv)
    committed, live = args.committed.expanduser(), args.live.expanduser()
    if args.action == "retrace":
        return retrace(committed, live)
    if not (committed / SPEC_FILE).exists() and not (live / SPEC_FILE).exists():
        ap.error(f"no {SPEC_FILE} in {committed} or {live}")
    if args.action == "start":
        return start(committed, live, args.dry_run, args.priority)
    if args.action == "collect":
        return collect(committed, live)
    if args.action == "record":
        return record(committed, live, args.to.expanduser() if args.to else None)
    return status(committed, live)


if __name__ == "__main__":
    sys.exit(main())
