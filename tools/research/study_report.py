"""The multi-seed study's section of docs/RESULTS.md (``tools/reproduce.py report``), from the
committed sweep folder ``runs/sweeps/study`` (and its optional arms): per arm and test map the
IQM over seeds of two rates, each with rliable's stratified-bootstrap 95 % interval: the
**capture rate** (test episodes that end captured) and the **tracking rate** (1 - collision -
out of bounds: the episodes that end without a failure, the paper's own reading of success;
docs/MODEL.md). Then the probability of improvement between arms with two seeds or more for
both, a verdict against the paper's figures for each reading, and every finished trial's own
figures. The tracking rate is computed from each eval file's outcome counts, so files written
before it was recorded read the same. Unfinished trials are listed as such; an arm's figures
carry their seed count, so a partial study is read as one.

rliable (the ``sweep`` extra) is imported inside ``study_md`` only; without it the section gives
the per-trial table and says what is missing.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any, Sequence

from uavsim.app.sweep.arms import (MIN_SEEDS, READINGS, TASKS, TRACKING_TASKS, arm_cell, arm_settings, capture,
                                   finished_trials, improvement_order, interval_against, load_eval, paper_figure,
                                   paper_threshold, tracking)
from uavsim.app.sweep.summary import metric_rows
from uavsim.app.evaluation.results import pct

LOITER = 0.05
"""A mean share of simple tests timing out at or above which the tracking verdict names an arm
apart: its tracking rate is then largely following without a capture."""


def _names(arms: Sequence[str]) -> str:
    return ", ".join(f"`{a}`" for a in arms)


def verdict_lines(by_arm: dict[str, list], stats: dict, poi: dict, baseline: str, *,
                  tasks: Sequence[tuple[str, str]] = TASKS, reading: str = "capture",
                  timeouts: dict[str, float | None] | None = None) -> list[str]:
    """The paper's claims read off the intervals and nothing else, for one reading of its success
    rate (``tasks``: that rate's (map, task) pairs): per arm with ``MIN_SEEDS`` seeds, does its IQM
    interval lie above the paper's figure on each map, and is it better than ``baseline``
    (P(arm > baseline) with its interval above 0.5)? An arm reproduces the paper when both hold on
    the simple map (the paper's ordering MPTD3 > TD3 and its >= 99 %).

    ``timeouts`` (arm -> mean share of its simple tests that time out), given for the tracking
    reading: an arm that meets both with ``LOITER`` or more of its tests timing out is named apart,
    since the tracking rate counts following without a capture as success."""
    ready = [a for a, trials in by_arm.items() if len(trials) >= MIN_SEEDS]
    if not ready:
        return []
    lines = ["", f"Against the paper, read as **{reading} rates** (arms with {MIN_SEEDS} seeds or more; the 95 % "
             "intervals decide, a point estimate alone does not): the IQM interval against the paper's figure, "
             f"and P(arm > {baseline}) against 0.5.", "",
             f"| arm | simple vs paper | complex vs paper | vs {baseline} on simple | vs {baseline} on complex |",
             "|---|---|---|---|---|"]
    reproduces, ordering, level, level_complex = [], [], [], []
    for arm in ready:
        algo = by_arm[arm][0].algo
        cells, order = [], []
        for scenario, task in tasks:
            est, figure = (stats.get(task) or {}).get(arm), paper_figure(algo, scenario)
            threshold = paper_threshold(figure)
            if est is None or threshold is None:
                cells.append("–")
            else:
                i = est["iqm"]
                cells.append(f"{interval_against(i.low, i.high, threshold)} ({figure})")
            e = (poi.get(task) or {}).get((arm, baseline))
            ok = baseline in ready and e is not None and arm != baseline
            order.append(f"{improvement_order(e.low, e.high)} (P = {e.point:.2f} [{e.low:.2f}, {e.high:.2f}])" if ok else "–")
        lines.append(f"| {arm} | {cells[0]} | {cells[1]} | {order[0]} | {order[1]} |")
        if algo == "td3":
            continue
        if cells[0].startswith("lies above"):
            level.append(arm)
        if cells[1].startswith("lies above"):
            level_complex.append(arm)
        if order[0].startswith("better"):
            ordering.append(arm)
            if cells[0].startswith("lies above"):
                reproduces.append(arm)
    mptd3 = [a for a in ready if by_arm[a][0].algo != "td3"]
    by = f"By the {reading} rate"
    loiter = {a: t for a in reproduces if (t := (timeouts or {}).get(a)) is not None and t >= LOITER}
    reproduces = [a for a in reproduces if a not in loiter]
    if reproduces:
        lines += ["", f"{by}, the paper is reproduced on simple (above its figure and better than {baseline}): "
                  + _names(reproduces) + "."]
    elif mptd3:
        text = (f"{by}, no MPTD3 arm with {MIN_SEEDS} seeds reproduces the paper on simple (above its figure "
                f"and better than {baseline}, both by their intervals). ")
        if ordering:
            text += (f"The paper's ordering on simple (better than {baseline}) holds for {_names(ordering)}, "
                     "none above the paper's figure by its interval.")
        else:
            text += f"None is better than {baseline} on simple, the paper's ordering."
        if level:
            text += (f" Above the paper's figure on simple but not better than {baseline} by its interval: "
                     f"{_names(level)}.")
        lines += ["", text]
    if loiter:
        one = len(loiter) == 1
        lines += ["", ", ".join(f"`{a}` ({pct(t)} of its simple tests end in a timeout)" for a, t in loiter.items())
                  + f" meet{'s' if one else ''} both too, but follow{'s' if one else ''} the evader without "
                  "capturing it, which the tracking rate counts as success (the capture rate is the one to read "
                  "there)."]
    if mptd3:
        lines.append("")
        lines.append(f"{by}, MPTD3 arms above the paper's figure on complex by their interval: "
                     f"{_names(level_complex) or 'none'}.")
    return lines


FAILURES = (("timeout_rate", "timeout"), ("out_of_bounds_rate", "out of bounds"), ("collision_rate", "collision"))


def _failure_lines(dirs: dict[str, Path], by_arm: dict[str, list], eval_seed: int) -> list[str]:
    """How each arm's uncaptured test episodes end: the mean over its finished seeds of each
    outcome's share of the test episodes (what lies between the two rates: a timeout is no capture
    but no failure; leaving the arena and hitting an obstacle are failures)."""
    lines = ["", "How the tests without a capture end, per arm: the mean over its seeds of each outcome's share "
             f"of the test episodes ({' / '.join(label for _, label in FAILURES)}). The capture rate counts "
             "all three against the arm, the tracking rate only the last two.", "",
             "| arm (seeds) | simple | complex |", "|---|---|---|"]
    for name, trials in by_arm.items():
        cells = []
        for scenario, _ in TASKS:
            evals = _evals(dirs, trials, scenario, eval_seed)
            cells.append(" / ".join(pct(sum(e[key] for e in evals) / len(evals)) for key, _ in FAILURES)
                         if evals else "–")
        seeds = "1 seed" if len(trials) == 1 else f"mean of {len(trials)}"
        lines.append(f"| {name} ({seeds}) | {cells[0]} | {cells[1]} |")
    return lines


def _evals(dirs: dict[str, Path], trials: list, scenario: str, seed: int) -> list[dict[str, Any]]:
    """``arm_evals`` for trials that may lie in different sweep folders (``dirs``: name -> run folder)."""
    return [e for t in trials if (e := load_eval(dirs[t.name], scenario, seed))]


def _folders(folders: Path | Sequence[Path]) -> list[Path]:
    return [Path(folders)] if isinstance(folders, (str, Path)) else [Path(f) for f in folders]


def finished_dirs(folders: Path | Sequence[Path]) -> list[Path]:
    """The finished trials' run folders: each sweep folder's in its file's trial order, folder by folder."""
    return [f / t.name for f in _folders(folders) for t in finished_trials(f)[1]]


def study_curves(folders: Path | Sequence[Path], out: Path, *, reps: int = 2000) -> Path | None:
    """The finished trials' learning curves, one line (IQM over seeds) and 95 % band per arm, as
    ``out`` (a PNG); None when no trial of the main study has finished (as ``study_md`` gives no
    section then). ``folders``: the study's sweep folder, or several (the main study first, then
    its optional arms)."""
    from uavsim.app.plots.study import plot_learning_curves

    folders = _folders(folders)
    if not finished_trials(folders[0])[1]:
        return None
    return plot_learning_curves(finished_dirs(folders), out, reps=reps)


def _mean_timeouts(dirs: dict[str, Path], trials: list, scenario: str, seed: int) -> float | None:
    evals = _evals(dirs, trials, scenario, seed)
    return sum(e["timeout_rate"] for e in evals) / len(evals) if evals else None


def study_md(folders: Path | Sequence[Path], *, reps: int = 2000, shown: str | Sequence[str] = "runs/sweeps/study",
             figure: str | None = None) -> list[str]:
    """The section's markdown lines ([] when the main folder has no finished trial); ``figure``, the
    path (relative to the page) of ``study_curves``' picture, is shown under the arms' table.

    ``folders``: the study's sweep folder, or the main one followed by sweeps of optional arms
    (``shown``: how each is named on the page). Their finished trials are read as one study, main
    arms first, so the main arms' figures are those the main folder gives alone (the bootstrap
    draws for the arms and pairs that follow come after theirs; each task draws from its own
    seeded generator, so adding the tracking rate moved no capture figure)."""
    folders = _folders(folders)
    shown = [shown] if isinstance(shown, str) else list(shown)
    if len(shown) != len(folders):
        shown += [str(f) for f in folders[len(shown):]]
    sweeps = [finished_trials(f) for f in folders]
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
    lines = [f"## The multi-seed study: MPTD3 against TD3 over seeds ({count})", "",
             f"`{shown[0]}` (`tools/sweeps/{sweep.name}.json`)"
             + "".join(f", and the optional arms in `{name}` (`tools/sweeps/{sw_.name}.json`)" for name, sw_, _ in optional)
             + f": {sweep.episodes} training episodes on the simple map per "
             f"trial, as in the paper; then 1000 test episodes on simple and on complex (deterministic policy, "
             f"last checkpoint, no picking; test episode i reset with seed {eval_seed} + i). Two rates per test "
             "([MODEL.md](MODEL.md) defines them): the **capture rate**, the share of test episodes that end "
             "captured, and the **tracking rate**, 1 - collision rate - out-of-bounds rate, the share that end "
             "without a failure (a capture or the time limit), which is how the paper's Sec. 5.1 ends a turn. "
             "Each cell is the IQM over the arm's seeds of one rate, with its 95 % stratified-bootstrap interval "
             f"(rliable, {reps} replications); *n* is the number of seeds. With 3 seeds the IQM is the mean. "
             f"An arm with fewer than {MIN_SEEDS} seeds is **provisional**: its interval (none with one seed) "
             "does not yet say how much seeds vary.", ""]
    stats = poi = None
    try:
        from uavsim.app.stats.report import aggregate

        result = aggregate([dirs[t.name] for t in done], reps=reps, seed=0,
                           tasks=[task for _, tasks in READINGS for _, task in tasks])
        stats, poi = result["stats"], result["poi"]
    except ImportError as exc:
        lines += [f"(rliable is not installed here, so there are no intervals: {exc}; "
                  "`pip install -e .[sweep]`.)", ""]
    lines += ["| arm | what it sets | n | simple: capture | simple: tracking | complex: capture | complex: tracking "
              "| paper (simple / complex) |", "|---|---|---|---|---|---|---|---|"]
    for name, trials in by_arm.items():
        cells = []
        for (scenario, task), (_, ttask) in zip(TASKS, TRACKING_TASKS):
            evals = _evals(dirs, trials, scenario, eval_seed)
            cells.append(arm_cell((stats or {}).get(task, {}).get(name), [capture(e) for e in evals], bold=True))
            cells.append(arm_cell((stats or {}).get(ttask, {}).get(name), [tracking(e) for e in evals], bold=True))
        algo = trials[0].algo
        n = f"{len(trials)}" + ("" if len(trials) >= MIN_SEEDS else f" of {seeds_asked[name]} (provisional)")
        lines.append(f"| {name} | {arm_settings(trials[0])} | {n} | " + " | ".join(cells) + " | "
                     f"{paper_figure(algo, 'simple')} / {paper_figure(algo, 'complex')} |")
    lines += _failure_lines(dirs, by_arm, eval_seed)
    if figure:
        lines += ["", f"![Training success of the study's arms: IQM over seeds with 95 % bands]({figure})", "",
                  "Training success (last 100 episodes, captures) against episode; the band is the 95 % "
                  "stratified-bootstrap interval over the arm's seeds (none with one seed)."]
    pairs = []
    order = list(by_arm)  # the sweep's arm order: each arm against those before it (the baseline first)
    for reading, tasks in READINGS:
        for scenario, task in tasks:
            for (x, y), e in ((poi or {}).get(task) or {}).items():
                if x not in order or y not in order or order.index(x) < order.index(y) \
                        or len(by_arm[x]) < 2 or len(by_arm[y]) < 2:
                    continue
                pairs.append(f"| {scenario} | {reading} | P({x} > {y}) | {e.point:.2f} | [{e.low:.2f}, {e.high:.2f}] |")
    if pairs:
        lines += ["", "Probability of improvement (arms with two seeds or more): the chance that a seed of the "
                  "first arm beats a seed of the second on that map's test, by each rate.", "",
                  "| map | rate | P(X > Y) | P | 95 % CI |", "|---|---|---|---|---|"] + pairs
    if stats is not None:
        baseline = next((a for a in order if by_arm[a][0].algo == "td3"), order[0])
        timeouts = {a: _mean_timeouts(dirs, trials, "simple", eval_seed) for a, trials in by_arm.items()}
        for reading, tasks in READINGS:
            lines += verdict_lines(by_arm, stats, poi, baseline=baseline, tasks=tasks, reading=reading,
                                   timeouts=timeouts if reading == "tracking" else None)
    lines += ["", "Every finished trial (capture rate, tracking rate):", "",
              "| trial | seed | capture simple / complex | tracking simple / complex | timeouts simple / complex "
              "| out of bounds simple / complex | env steps | training hours |", "|---|---|---|---|---|---|---|---|"]
    for t in done:
        run_dir = dirs[t.name]
        s, c = load_eval(run_dir, "simple", eval_seed), load_eval(run_dir, "complex", eval_seed)
        last = metric_rows(run_dir / "metrics.csv")[-1]

        def rate(e, key):
            if not e:
                return "–"
            return pct(capture(e) if key == "capture" else tracking(e) if key == "tracking" else e[key])

        lines.append(f"| `{t.name}` | {t.seed} | {rate(s, 'capture')} / {rate(c, 'capture')} | "
                     f"{rate(s, 'tracking')} / {rate(c, 'tracking')} | "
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
