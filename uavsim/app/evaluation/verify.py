"""Re-run committed tests with today's code and say which episodes came out otherwise.

Each eval JSON records what it tested (``meta``: checkpoint, scenario and its hash, noise, env
settings; the first seed; the protocol ``evaluation.SEEDING``) and, since ``per_episode``
exists, the outcome and length of every episode. ``verify_file`` flies the same episodes again
(``train_cmd.evaluate_checkpoint``, the function ``uavsim evaluate`` runs) and compares them
episode by episode; for a file without ``per_episode`` it compares the outcome counts and the
mean steps. With ``write`` the file gets today's figures and its per-episode record.

Why episodes can differ at all: the env's seeded episodes are the same on every machine, but
the actor's matrix products round differently on CPUs with other vector units (AVX2, AVX-512)
or another BLAS, so an action can differ in its last bits, and an episode that ends close to a
threshold (a capture near the time limit, a turn at the border) can end otherwise.

    python tools/reproduce.py verify                          # every committed eval file
    python tools/reproduce.py verify --episodes 50 FILE...    # their first 50 episodes
    python tools/reproduce.py verify --write FILE...          # store today's figures in them
"""
from __future__ import annotations

import json
import os
import platform
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable

from uavsim.app.evaluation.results import LETTER_OUTCOMES, OUTCOME_LETTERS, SEEDING

DEFAULT_GLOBS = ("runs/sweeps/*/*/eval-*.json", "docs/results/eval-*.json", "runs/repro/*/eval*.json")
"""The committed eval files, the study's trials first."""


@dataclass
class Verified:
    """One file's re-run against what it records."""

    path: Path
    episodes: int
    """Episodes re-run (the file's, or its first N)."""
    per_episode: bool
    """Whether the file had a per-episode record to compare with."""
    differing: list[dict[str, Any]] = field(default_factory=list)
    """Episodes whose outcome or steps differ: index, seed, old and new (outcome, steps)."""
    counts: dict[str, tuple[int, int]] = field(default_factory=dict)
    """Outcome -> (recorded, today's) where they differ (compared for a whole re-run)."""
    mean_steps: tuple[float, float] | None = None
    """(recorded, today's) where they differ (a whole re-run)."""
    notes: list[str] = field(default_factory=list)
    written: bool = False

    comparable: bool = True
    """False where nothing could be compared (a part of a file without per-episode record, another map)."""

    @property
    def same(self) -> bool:
        return self.comparable and not self.differing and not self.counts and self.mean_steps is None

    def line(self) -> str:
        head = f"{self.path}: {self.episodes} episodes"
        if self.per_episode:
            head += f", {len(self.differing)} differ"
            shown = [f"#{d['index']} (seed {d['seed']}) {d['old'][0]}/{d['old'][1]} -> {d['new'][0]}/{d['new'][1]}"
                     for d in self.differing[:20]]
            if len(self.differing) > 20:
                shown.append(f"... {len(self.differing) - 20} more")
            if shown:
                head += ": " + ", ".join(shown)
        elif not self.comparable:
            head += ", not compared"
        elif self.same:
            head += ", no per-episode record; outcome counts and mean steps agree"
        else:
            head += ", no per-episode record; differs:"
        parts = [f"{o} {a} -> {b}" for o, (a, b) in self.counts.items()]
        if self.mean_steps is not None:
            parts.append(f"mean steps {self.mean_steps[0]:g} -> {self.mean_steps[1]:g}")
        if parts:
            head += (" " if not self.per_episode else "; ") + ", ".join(parts)
        for note in self.notes:
            head += f"\n    {note}"
        if self.written:
            head += "\n    written with today's figures"
        return head


def cpu_description() -> str:
    """The CPU that measured a figure, as a result file records it: model and widest vector unit."""
    model, flags = platform.processor() or platform.machine(), set()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            key, _, value = line.partition(":")
            if key.strip() == "model name" and model in ("", platform.machine(), platform.processor()):
                model = value.strip()
            elif key.strip() == "flags":
                flags = set(value.split())
    except OSError:
        pass
    vector = next((name for flag, name in (("avx512f", "AVX-512"), ("avx2", "AVX2"), ("avx", "AVX"),
                                           ("asimd", "NEON")) if flag in flags), None)
    kernel = os.environ.get("OPENBLAS_CORETYPE")  # OpenBLAS told to use another CPU's kernels
    return (f"{model}, {platform.machine()}" + (f", {vector}" if vector else "")
            + (f", OpenBLAS kernels for {kernel}" if kernel else ""))


def default_files(root: Path) -> list[Path]:
    """The committed eval files (``DEFAULT_GLOBS``), relative to ``root`` as the output names them."""
    seen: dict[Path, None] = {}
    for pattern in DEFAULT_GLOBS:
        for p in sorted(root.glob(pattern)):
            seen.setdefault(p.relative_to(root), None)
    return list(seen)


def resolve_checkpoint(path: Path, recorded: str, root: Path) -> Path:
    """The checkpoint a result file names: relative to the file's own folder (a sweep trial's
    file lies in its run folder), else to the checkout; a ValueError naming the file if neither."""
    p = Path(recorded)
    candidates = [p] if p.is_absolute() else [path.parent / p, root / p]
    for c in candidates:
        if c.is_file():
            return c
    raise ValueError(f"{path}: meta.checkpoint {recorded!r}: no such file "
                     f"(looked in {', '.join(str(c) for c in candidates)})")


def _settings_for(meta: dict[str, Any], ckpt: Path) -> tuple[dict[str, Any], bool]:
    """The env settings that give the map the file records (``meta.scenario_hash``), and whether
    one did. First those it records (``meta.env_settings``), with today's default of flying an agent
    with the lidar and reward it trained with where they say nothing; then without that default
    (the map's own values), as a file written before the default, or before it recorded its
    settings, was measured. A file without a hash gets the first."""
    from uavsim.app.envs import kwargs as envkw
    from uavsim.app.zoo import catalog
    from uavsim.app import envs
    from uavsim.params import OVERRIDES
    from uavsim.scenario import load_scenario, scenario_hash

    recorded = {k: v for k, v in dict(meta.get("env_settings") or {}).items() if k != "noise"}
    want = meta.get("scenario_hash")
    if not want:
        return recorded, True
    run = catalog.load_policy(ckpt).run or {}
    candidates = [recorded]
    try:
        tested = load_scenario(meta["scenario"])
    except (ValueError, OSError):
        tested = None
    if tested is not None and run:
        own = {}
        for flat in envs.trained_settings(run, tested, given=recorded):
            section, key = OVERRIDES[flat]
            own[flat] = getattr(getattr(tested, section), key)
        if own:
            candidates.append({**own, **recorded})
    for settings in candidates:
        choice = envs.choose_flight_env(scenario=meta["scenario"], settings=envkw.merge(settings or None,
                                        noise=bool(meta.get("noise"))), trained=run, announce=False)
        env = envs.make_env(choice)
        try:
            if scenario_hash(env.unwrapped.scenario) == want:
                return settings, True
        finally:
            env.close()
    return recorded, False


def _require(data: dict[str, Any], path: Path) -> dict[str, Any]:
    meta = data.get("meta")
    if not isinstance(meta, dict):
        raise ValueError(f"{path}: no meta object: not a uavsim evaluate result")
    for key in ("checkpoint", "scenario"):
        if not isinstance(meta.get(key), str):
            raise ValueError(f"{path}: meta.{key} missing: the file does not say what it tested")
    if not isinstance(data.get("episodes"), int) or not isinstance(data.get("seed"), int):
        raise ValueError(f"{path}: episodes and seed must be integers")
    if meta.get("seeding") != SEEDING:
        raise ValueError(f"{path}: meta.seeding is {meta.get('seeding')!r}, not today's protocol {SEEDING!r}: "
                         "its episodes cannot be flown again")
    per = data.get("per_episode")
    if per is not None and (not isinstance(per, dict) or len(per.get("outcomes", "")) != len(per.get("steps", []))
                            or len(per["outcomes"]) != data["episodes"]):
        raise ValueError(f"{path}: per_episode: outcomes and steps must both list all {data['episodes']} episodes")
    return meta


def verify_file(path: str | Path, root: Path, *, episodes: int | None = None, write: bool = False,
                workers: int = 1, threads: int = 1) -> Verified:
    """Re-run the test ``path`` records (its first ``episodes`` episodes) and compare."""
    from agents.fileio import atomic_write_json
    from uavsim.app.evaluation.checkpoint import evaluate_checkpoint

    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise ValueError(f"{path}: cannot read it as JSON ({exc})") from None
    meta = _require(data, path)
    total = data["episodes"]
    n = total if episodes is None else min(int(episodes), total)
    if n < 1:
        raise ValueError(f"--episodes: must be >= 1, got {episodes}")
    if write and n < total:
        raise ValueError(f"{path}: --write needs all {total} episodes re-run, not {n}")
    ckpt = resolve_checkpoint(path, meta["checkpoint"], root)
    settings, matched = _settings_for(meta, ckpt)
    with tempfile.TemporaryDirectory() as tmp:
        ev = evaluate_checkpoint(ckpt, scenario=meta["scenario"], episodes=n, noise=bool(meta.get("noise")),
                                 seed=data["seed"], out=Path(tmp) / "eval.json", threads=threads, workers=workers,
                                 env_kwargs=settings or None)
    new = ev.result
    out = Verified(path, n, data.get("per_episode") is not None)
    if not matched:
        out.comparable = False
        out.notes.append(f"the map {meta['scenario']!r} is not the one tested (hash {meta['scenario_hash'][:12]} "
                         f"recorded, {str(new.meta.get('scenario_hash'))[:12]} today): not comparable, not written")
        write = False
    if out.per_episode:
        old = data["per_episode"]
        for i in range(n):
            was = (old["outcomes"][i], int(old["steps"][i]))
            now = (new.per_episode["outcomes"][i], new.per_episode["steps"][i])
            if was != now:
                out.differing.append({"index": i, "seed": data["seed"] + i, "old": was, "new": now})
    if n == total:
        for outcome in dict.fromkeys([*data.get("outcomes", {}), *new.outcomes]):
            a, b = int(data.get("outcomes", {}).get(outcome, 0)), int(new.outcomes.get(outcome, 0))
            if a != b:
                out.counts[outcome] = (a, b)
        if data.get("mean_steps") is not None and abs(float(data["mean_steps"]) - new.mean_steps) > 1e-9:
            out.mean_steps = (float(data["mean_steps"]), new.mean_steps)
    elif not out.per_episode:
        out.comparable = False
        out.notes.append(f"no per-episode record: the first {n} of {total} episodes cannot be compared "
                         f"(today: {', '.join(f'{o} {c}' for o, c in new.outcomes.items() if c)})")
    if write:
        fresh = new.to_dict()
        added = {k: v for k, v in new.meta.items() if k not in meta}  # e.g. env_settings, in older files
        fresh["meta"] = {**meta, **added, "evaluator": new.meta["evaluator"], "measured_on": cpu_description()}
        if fresh != data:
            atomic_write_json(path, fresh)
            out.written = True
    return out


def flips(results: Iterable[Verified]) -> dict[str, int]:
    """How the differing episodes changed: 'old -> new' outcome names -> episodes, and
    "same outcome, other steps" -> episodes that only ended at another step."""
    kinds: dict[str, int] = {}
    for r in results:
        for d in r.differing:
            if d["old"][0] == d["new"][0]:
                key = "same outcome, other steps"
            else:
                key = f"{LETTER_OUTCOMES.get(d['old'][0], '?')} -> {LETTER_OUTCOMES.get(d['new'][0], '?')}"
            kinds[key] = kinds.get(key, 0) + 1
    return kinds


SUMMARY_KIND = "uavsim verify"


def summary_record(results: Iterable[Verified], cpu: str, command: str) -> dict[str, Any]:
    """What a verify run found, as ``docs/results/verify.json`` keeps it (RESULTS.md quotes it):
    per file the episodes that differ, or the outcome counts and mean steps that moved."""
    files = []
    for r in results:
        files.append({"file": Path(r.path).as_posix(), "episodes": r.episodes, "per_episode": r.per_episode,
                      "compared": r.comparable, "differing": [{**d, "old": list(d["old"]), "new": list(d["new"])}
                                                              for d in r.differing],
                      "counts": {o: list(v) for o, v in r.counts.items()},
                      "mean_steps": list(r.mean_steps) if r.mean_steps else None})
    return {"kind": SUMMARY_KIND, "measured_on": cpu, "openblas_coretype": os.environ.get("OPENBLAS_CORETYPE"),
            "command": command, "files": files}


def moved_episodes(entry: dict[str, Any]) -> int:
    """Episodes of one ``summary_record`` file entry that ended otherwise: those listed, or for a
    file without per-episode record the least that explains its counts (half the summed changes)."""
    if entry["per_episode"]:
        return len(entry["differing"])
    return sum(abs(b - a) for a, b in entry["counts"].values()) // 2


def record_stats(record: dict[str, Any]) -> dict[str, Any]:
    """A ``summary_record``'s totals over the files it compared: how many moved, the episodes that
    ended at another step with the same outcome, those that ended otherwise (by kind, for files
    with per-episode records; else the least count changes explain), and the most in one file."""
    files = [f for f in record["files"] if f["compared"]]
    moved = [f for f in files if moved_episodes(f) or f["counts"] or f["mean_steps"]]
    same_outcome, other = 0, {}
    for f in files:
        for d in f["differing"]:
            if d["old"][0] == d["new"][0]:
                same_outcome += 1
            else:
                key = f"{LETTER_OUTCOMES.get(d['old'][0], '?')} -> {LETTER_OUTCOMES.get(d['new'][0], '?')}"
                other[key] = other.get(key, 0) + 1
        if not f["per_episode"] and f["counts"]:
            other["outcome counts moved"] = other.get("outcome counts moved", 0) + moved_episodes(f)
    flipped = [{"file": f["file"], **d} for f in files for d in f["differing"] if d["old"][0] != d["new"][0]]
    return {"files": len(files), "moved": len(moved), "same_outcome_other_steps": same_outcome, "flipped": flipped,
            "other_outcome": other, "most_in_one_file": max((moved_episodes(f) for f in files), default=0),
            "episodes": max((f["episodes"] for f in files), default=0), "moved_files": moved}


def verify(files: list[str], root: Path, *, episodes: int | None, write: bool, workers: int = 1,
           threads: int = 1, summary: Path | None = None) -> int:
    """Print one line per file (``Verified.line``) and a total; 1 if any file differs or failed.
    ``summary``: also write ``summary_record`` there."""
    paths = [Path(f) for f in files] if files else [root / p for p in default_files(root)]
    if not paths:
        print("no eval files to verify")
        return 1
    print(f"verifying {len(paths)} file(s) on {cpu_description()}", flush=True)
    done: list[Verified] = []
    failed = 0
    for p in paths:
        try:
            r = verify_file(p, root, episodes=episodes, write=write, workers=workers, threads=threads)
        except ValueError as exc:
            print(f"{p}: error: {exc}", flush=True)
            failed += 1
            continue
        done.append(r)
        if r.path.is_absolute() and r.path.is_relative_to(root):
            r.path = r.path.relative_to(root)  # named as the checkout names it
        print(r.line(), flush=True)
    moved = [r for r in done if r.comparable and not r.same]
    apart = [r for r in done if not r.comparable]
    most = max((len(r.differing) for r in done), default=0)
    print(f"{len(done)} file(s) re-run: {len(done) - len(moved) - len(apart)} identical, {len(moved)} differ, "
          f"{len(apart)} not compared "
          f"(at most {most} episodes in one file{'; ' if flips(done) else ''}"
          f"{', '.join(f'{k}: {v}' for k, v in flips(done).items())}){f'; {failed} failed' if failed else ''}",
          flush=True)
    if summary is not None:
        from agents.fileio import atomic_write_json

        command = "python tools/reproduce.py verify" + (f" --episodes {episodes}" if episodes else "") + \
            (" --write" if write else "") + "".join(f" {p.as_posix()}" for p in map(Path, files))
        atomic_write_json(summary, summary_record(done, cpu_description(), command))
    return 1 if moved or apart or failed else 0


__all__ = ["OUTCOME_LETTERS", "Verified", "verify", "verify_file", "default_files", "cpu_description"]
