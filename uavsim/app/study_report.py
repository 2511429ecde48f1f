"""The multi-seed study's section of docs/RESULTS.md (``tools/reproduce.py report``), from the
committed sweep folder ``runs/sweeps/study``: per arm the IQM over seeds of the test success
rates with rliable's stratified-bootstrap 95 % intervals, the probability of improvement between
arms that have two seeds or more, and every finished trial's own figures. Unfinished trials are
listed as such; an arm's figures carry their seed count, so a partial study is read as one.

rliable (the ``sweep`` extra) is imported inside ``study_md`` only; without it the section gives
the per-trial table and says what is missing.
"""
from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any, Sequence

from uavsim.app.experiments import PAPER

TASKS = (("simple", "test:simple-s12345"), ("complex", "test:complex-s12345"))
MIN_SEEDS = 3
"""Seeds per arm the issue asks for before an arm's figures count as a result."""


def _pct(x: float | None) -> str:
    return "–" if x is None else f"{100 * x:.1f} %"


def arm_evals(folder: Path, trials: list, scenario: str, seed: int) -> list[dict[str, Any]]:
    """The test files of ``trials`` on ``scenario`` (those that have one), in the trials' order."""
    return [e for t in trials if (e := _eval(folder / t.name, scenario, seed))]


def arm_cell(est: dict | None, rates: list[float], *, bold: bool = False) -> str:
    """One arm's test success on one map, for a table cell: the IQM over its seeds with the 95 %
    interval; with one seed the rate alone (no interval); without rliable (``est`` None) the plain
    mean of ``rates``, the seeds' own rates. Shared by RESULTS' study table and a shipped card."""
    if est is None:
        return f"mean {_pct(sum(rates) / len(rates))}" if rates else "–"
    i = est["iqm"]
    if len(rates) == 1:
        return f"{100 * i.point:.1f} % (one seed)"
    point = f"**{100 * i.point:.1f} %**" if bold else f"{100 * i.point:.1f} %"
    return f"{point} [{100 * i.low:.1f}, {100 * i.high:.1f}]"


def _paper(algo: str, scenario: str) -> str:
    return PAPER.get((algo, scenario, False)) or "–"


def paper_threshold(figure: str) -> float | None:
    """The paper's success rate as a fraction: "> 99 %" -> 0.99, "99.8 %" -> 0.998; None for "–"."""
    m = re.search(r"(\d+(?:\.\d+)?)\s*%", figure)
    return float(m.group(1)) / 100 if m else None


def _against(low: float, high: float, threshold: float) -> str:
    """Where a 95 % interval lies against a figure: above it, below it, or across it."""
    if low >= threshold:
        return "lies above it"
    if high < threshold:
        return "lies below it"
    return "spans it"


def _order(low: float, high: float) -> str:
    """What a P(X > Y) interval says: X better (above 0.5), worse (below), or not separated."""
    if low > 0.5:
        return "better"
    if high < 0.5:
        return "worse"
    return "not separated"


def verdict_lines(by_arm: dict[str, list], stats: dict, poi: dict, baseline: str) -> list[str]:
    """Issue 12's question, read off the intervals and nothing else: per arm with ``MIN_SEEDS``
    seeds, does its IQM interval lie above the paper's figure on each map, and is it better than
    ``baseline`` (P(arm > baseline) with its interval above 0.5)? An arm reproduces the paper when
    both hold on the simple map (the paper's ordering MPTD3 > TD3 and its >= 99 %)."""
    ready = [a for a, trials in by_arm.items() if len(trials) >= MIN_SEEDS]
    if not ready:
        return []
    lines = ["", f"Against the paper (arms with {MIN_SEEDS} seeds or more; the 95 % intervals decide, a point "
             "estimate alone does not): the IQM interval against the paper's figure, and P(arm > "
             f"{baseline}) against 0.5.", "",
             f"| arm | simple vs paper | complex vs paper | vs {baseline} on simple | vs {baseline} on complex |",
             "|---|---|---|---|---|"]
    reproduces, ordering = [], []
    for arm in ready:
        algo = by_arm[arm][0].algo
        cells, order = [], []
        for scenario, task in TASKS:
            est, figure = (stats.get(task) or {}).get(arm), _paper(algo, scenario)
            threshold = paper_threshold(figure)
            if est is None or threshold is None:
                cells.append("–")
            else:
                i = est["iqm"]
                cells.append(f"{_against(i.low, i.high, threshold)} ({figure})")
            e = (poi.get(task) or {}).get((arm, baseline))
            ok = baseline in ready and e is not None and arm != baseline
            order.append(f"{_order(e.low, e.high)} (P = {e.point:.2f} [{e.low:.2f}, {e.high:.2f}])" if ok else "–")
        lines.append(f"| {arm} | {cells[0]} | {cells[1]} | {order[0]} | {order[1]} |")
        if algo != "td3" and order[0].startswith("better"):
            ordering.append(arm)
            if cells[0].startswith("lies above"):
                reproduces.append(arm)
    mptd3 = [a for a in ready if by_arm[a][0].algo != "td3"]
    if reproduces:
        lines += ["", f"Reproduces the paper on simple (above its figure and better than {baseline}): "
                  + ", ".join(f"`{a}`" for a in reproduces) + "."]
    elif mptd3:
        lines += ["", f"No MPTD3 arm with {MIN_SEEDS} seeds reproduces the paper on simple (above its figure "
                  f"and better than {baseline}, both by their intervals). "
                  + (f"The paper's ordering on simple (better than {baseline}) holds for "
                     + ", ".join(f"`{a}`" for a in ordering) + ", none above the paper's figure by its interval."
                     if ordering else f"None is better than {baseline} on simple, the paper's ordering.")
                  + " What the evidence says instead: \"What the study says\" in \"What we found\", below."]
    return lines


def _differs(trial: Any) -> str:
    """The arm's settings, from one of its trials (all but the seed are the arm's)."""
    parts = [trial.algo] + [f"{k}={json.dumps(v)}" for k, v in sorted(trial.agent.items())]
    parts += [f"{k}={json.dumps(v)}" for k, v in sorted(trial.env.items())]
    return " ".join(parts)


FAILURES = (("timeout_rate", "timeout"), ("out_of_bounds_rate", "out of bounds"), ("collision_rate", "collision"))


def _failure_lines(dirs: dict[str, Path], by_arm: dict[str, list], eval_seed: int) -> list[str]:
    """How each arm's failed test episodes end: the mean over its finished seeds of each failure's
    share of the test episodes (the reasons behind a success rate: loitering to the time limit,
    leaving the arena, hitting an obstacle)."""
    lines = ["", "How the failed tests end, per arm: the mean over its seeds of each outcome's share of the "
             f"test episodes ({' / '.join(label for _, label in FAILURES)}).", "",
             "| arm (seeds) | simple | complex |", "|---|---|---|"]
    for name, trials in by_arm.items():
        cells = []
        for scenario, _ in TASKS:
            evals = _evals(dirs, trials, scenario, eval_seed)
            cells.append(" / ".join(_pct(sum(e[key] for e in evals) / len(evals)) for key, _ in FAILURES)
                         if evals else "–")
        seeds = "1 seed" if len(trials) == 1 else f"mean of {len(trials)}"
        lines.append(f"| {name} ({seeds}) | {cells[0]} | {cells[1]} |")
    return lines


def _evals(dirs: dict[str, Path], trials: list, scenario: str, seed: int) -> list[dict[str, Any]]:
    """``arm_evals`` for trials that may lie in different sweep folders (``dirs``: name -> run folder)."""
    return [e for t in trials if (e := _eval(dirs[t.name], scenario, seed))]


def _eval(run_dir: Path, scenario: str, seed: int) -> dict[str, Any] | None:
    path = run_dir / f"eval-{scenario}-s{seed}.json"
    return json.loads(path.read_text()) if path.exists() else None


def _finished(folder: Path):
    """(the sweep, its finished trials), or (None, []) when ``folder`` is no sweep folder."""
    from uavsim.app.sweep.model import SPEC_FILE
    from uavsim.app.sweep.spec import load_sweep
    from uavsim.app.sweep.summary import _trial_finished

    if not (folder / SPEC_FILE).exists():
        return None, []
    sweep = load_sweep(folder / SPEC_FILE)
    return sweep, [t for t in sweep.trials if _trial_finished(folder / t.name, sweep)]


def _folders(folders: Path | Sequence[Path]) -> list[Path]:
    return [Path(folders)] if isinstance(folders, (str, Path)) else [Path(f) for f in folders]


def _done_dirs(folders: Path | Sequence[Path]) -> list[Path]:
    """The finished trials' run folders: each sweep folder's in its file's trial order, folder by folder."""
    return [f / t.name for f in _folders(folders) for t in _finished(f)[1]]


def study_curves(folders: Path | Sequence[Path], out: Path, *, reps: int = 2000) -> Path | None:
    """The finished trials' learning curves, one line (IQM over seeds) and 95 % band per arm, as
    ``out`` (a PNG); None when no trial of the main study has finished (as ``study_md`` gives no
    section then). ``folders``: the study's sweep folder, or several (the main study first, then
    its optional arms)."""
    from uavsim.app.aggregate_plots import plot_learning_curves

    folders = _folders(folders)
    if not _finished(folders[0])[1]:
        return None
    return plot_learning_curves(_done_dirs(folders), out, reps=reps)


def study_md(folders: Path | Sequence[Path], *, reps: int = 2000, shown: str | Sequence[str] = "runs/sweeps/study",
             figure: str | None = None) -> list[str]:
    """The section's markdown lines ([] when the main folder has no finished trial); ``figure``, the
    path (relative to the page) of ``study_curves``' picture, is shown under the arms' table.

    ``folders``: the study's sweep folder, or the main one followed by sweeps of optional arms
    (``shown``: how each is named on the page). Their finished trials are read as one study, main
    arms first, so the main arms' figures are those the main folder gives alone (the bootstrap
    draws for the arms and pairs that follow come after theirs)."""
    from uavsim.app.sweep.summary import _metric_rows

    folders = _folders(folders)
    shown = [shown] if isinstance(shown, str) else list(shown)
    if len(shown) != len(folders):
        shown += [str(f) for f in folders[len(shown):]]
    sweeps = [_finished(f) for f in folders]
    sweep, main_done = sweeps[0]
    if not main_done:
        return []
    done = [t for _, d in sweeps for t in d]
    dirs = {t.name: f / t.name for f, (_, d) in zip(folders, sweeps) for t in d}
    eval_seed = int((sweep.evaluate or {}).get("seed", 12345))
    by_arm: dict[str, list] = {}
    for t in done:
        by_arm.setdefault(t.arm or t.algo, []).append(t)
    unfinished = [t.name for sw_, d in sweeps if sw_ is not None for t in sw_.trials if t not in d]
    seeds_asked = {t.arm or t.algo: len({u.seed for u in sw_.trials}) for sw_, _ in sweeps if sw_ is not None
                   for t in sw_.trials}
    optional = [(name, sw_, d) for name, (sw_, d) in zip(shown[1:], sweeps[1:]) if sw_ is not None]
    count = f"{len(main_done)} of {len(sweep.trials)} trials done" + "".join(
        f"; optional arms: {len(d)} of {len(sw_.trials)}" for _, sw_, d in optional)
    lines = [f"## The multi-seed study: why our MPTD3 trailed TD3 ({count})", "",
             f"`{shown[0]}` (`tools/sweeps/{sweep.name}.json`)"
             + "".join(f", and the optional arms in `{name}` (`tools/sweeps/{sw_.name}.json`)" for name, sw_, _ in optional)
             + f": {sweep.episodes} training episodes on the simple map per "
             f"trial, as in the paper; then 1000 test episodes on simple and on complex (deterministic policy, "
             f"last checkpoint, no picking; test episode i reset with seed {eval_seed} + i). Each cell is the "
             "IQM over the arm's seeds of the test success rate, with its 95 % stratified-bootstrap interval "
             f"(rliable, {reps} replications); *n* is the number of seeds. With 3 seeds the IQM is the mean. "
             f"An arm with fewer than {MIN_SEEDS} seeds is **provisional**: its interval (none with one seed) "
             "does not yet say how much seeds vary.", ""]
    stats = poi = None
    try:
        from uavsim.app.aggregate import aggregate

        result = aggregate([dirs[t.name] for t in done], reps=reps, seed=0, tasks=[task for _, task in TASKS])
        stats, poi = result["stats"], result["poi"]
    except ImportError as exc:
        lines += [f"(rliable is not installed here, so there are no intervals: {exc}; "
                  "`pip install -e .[sweep]`.)", ""]
    lines += ["| arm | what it sets | n | simple: IQM [95 % CI] | complex: IQM [95 % CI] | paper (simple / complex) |",
              "|---|---|---|---|---|---|"]
    for name, trials in by_arm.items():
        cells = []
        for scenario, task in TASKS:
            rates = [e["success_rate"] for e in _evals(dirs, trials, scenario, eval_seed)]
            cells.append(arm_cell((stats or {}).get(task, {}).get(name), rates, bold=True))
        algo = trials[0].algo
        n = f"{len(trials)}" + ("" if len(trials) >= MIN_SEEDS else f" of {seeds_asked[name]} (provisional)")
        lines.append(f"| {name} | {_differs(trials[0])} | {n} | {cells[0]} | {cells[1]} | "
                     f"{_paper(algo, 'simple')} / {_paper(algo, 'complex')} |")
    lines += _failure_lines(dirs, by_arm, eval_seed)
    if figure:
        lines += ["", f"![Training success of the study's arms: IQM over seeds with 95 % bands]({figure})", "",
                  "Training success (last 100 episodes) against episode; the band is the 95 % stratified-bootstrap "
                  "interval over the arm's seeds (none with one seed)."]
    pairs = []
    order = list(by_arm)  # the sweep's arm order: each arm against those before it (the baseline first)
    for scenario, task in TASKS:
        for (x, y), e in ((poi or {}).get(task) or {}).items():
            if x not in order or y not in order or order.index(x) < order.index(y) \
                    or len(by_arm[x]) < 2 or len(by_arm[y]) < 2:
                continue
            pairs.append(f"| {scenario} | P({x} > {y}) | {e.point:.2f} | [{e.low:.2f}, {e.high:.2f}] |")
    if pairs:
        lines += ["", "Probability of improvement (arms with two seeds or more): the chance that a seed of the "
                  "first arm beats a seed of the second on that map's test.", "",
                  "| map | P(X > Y) | P | 95 % CI |", "|---|---|---|---|"] + pairs
    if stats is not None:
        lines += verdict_lines(by_arm, stats, poi,
                               baseline=next((a for a in order if by_arm[a][0].algo == "td3"), order[0]))
    lines += ["", "Every finished trial:", "",
              "| trial | seed | test simple | test complex | timeouts simple / complex | out of bounds simple / complex "
              "| env steps | training hours |", "|---|---|---|---|---|---|---|---|"]
    for t in done:
        run_dir = dirs[t.name]
        s, c = _eval(run_dir, "simple", eval_seed), _eval(run_dir, "complex", eval_seed)
        last = _metric_rows(run_dir / "metrics.csv")[-1]

        def rate(e, key):
            return _pct(e[key]) if e else "–"

        lines.append(f"| `{t.name}` | {t.seed} | {rate(s, 'success_rate')} | {rate(c, 'success_rate')} | "
                     f"{rate(s, 'timeout_rate')} / {rate(c, 'timeout_rate')} | "
                     f"{rate(s, 'out_of_bounds_rate')} / {rate(c, 'out_of_bounds_rate')} | "
                     f"{int(last['total_steps']):,} | {float(last['wall_time']) / 3600:.2f} |")
    if unfinished:
        lines += ["", f"Not yet run or unfinished: {', '.join(f'`{n}`' for n in unfinished)} "
                  "(docs/SWEEPS.md says how the study goes on). No conclusion is drawn from an arm "
                  "until it has its seeds.", ""]
    else:
        lines.append("")
    return lines
