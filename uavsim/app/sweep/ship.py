"""Ship a finished sweep trial as a named agent: ``uavsim sweep --ship TRIAL_DIR --out models/NAME``.

It writes ``actor.pt`` (``agents.export_actor`` of the trial's final checkpoint: no checkpoint
picking) and a ``MODEL_CARD.md`` that says how it was made and how it did:

* the ``uavsim train`` command that trains the same run outside the sweep (a trial is the
  ordinary training loop; ``train_command``),
* its training figures and agent config, its own tests (the sweep's ``evaluate`` files),
* and its arm across seeds: the IQM over the arm's finished seeds with rliable's 95 %
  stratified-bootstrap interval per test map, beside the paper's figure, and, once the arm has
  ``arms.MIN_SEEDS`` seeds, where that interval lies against the paper's figure and
  P(arm > TD3). A card never hides that the shipped seed is one of several.

Which seed to ship is the caller's choice; the study's rule (docs/SWEEPS.md) is seed 0, fixed
before any result, never the best seed. The folder must not hold an agent already: move the old
one to its variant name first (``git mv``), so no shipped agent is overwritten by accident.
"""
from __future__ import annotations

import json
import os
import platform
import shlex
from pathlib import Path
from typing import Any

from uavsim.app.sweep import arms
from uavsim.app.sweep.model import DEFAULT_ENV_ID, SPEC_FILE, SweepError, Trial
from uavsim.app.sweep.spec import load_sweep
from uavsim.app.sweep.summary import trial_finished
from uavsim.app.zoo import cards
from uavsim.app.evaluation.results import pct
from uavsim.app.zoo.cards import training_summary

CARD = "MODEL_CARD.md"


def _value(v: Any) -> str:
    return v if isinstance(v, str) else json.dumps(v)


def _shown_path(p: str) -> str:
    """A scenario path as a user would type it: relative to the working folder when inside it."""
    path = Path(p)
    if not path.is_absolute():
        return p
    try:
        return os.path.relpath(path, Path.cwd()) if path.is_relative_to(Path.cwd()) else p
    except ValueError:
        return p


def train_command(t: Trial, episodes: int) -> str:
    """The ``uavsim train`` command line that trains trial ``t`` outside the sweep, the same run
    (one torch thread, as a sweep trial on one CPU)."""
    args = ["uavsim", "train", "--algo", t.algo]
    if t.env_id != DEFAULT_ENV_ID:
        args += ["--env", t.env_id]
    elif t.scenario is not None:
        args += ["--scenario", _shown_path(t.scenario)]
    if t.noise is not None:
        args.append("--noise" if t.noise else "--no-noise")
    args += ["--seed", str(t.seed), "--episodes", str(episodes), "--threads", "1"]
    for key, value in sorted(t.agent.items()):
        args += ["--set", f"{key}={_value(value)}"]
    if t.env:
        args += ["--env-kwargs", *(f"{k}={_value(v)}" for k, v in sorted(t.env.items()))]
    return shlex.join(args)


def _find_trial(trial_dir: Path):
    """(sweep folder, sweep, trial) of a finished trial's run folder; SweepError otherwise."""
    folder = trial_dir.parent
    if not (folder / SPEC_FILE).exists():
        raise SweepError(f"{trial_dir}: not a trial folder of a sweep (no {SPEC_FILE} in {folder})")
    sweep = load_sweep(folder / SPEC_FILE)
    trial = next((t for t in sweep.trials if t.name == trial_dir.name), None)
    if trial is None:
        raise SweepError(f"{trial_dir}: sweep {sweep.name!r} has no trial {trial_dir.name!r} "
                         f"(its trials: {', '.join(t.name for t in sweep.trials)})")
    if not trial_finished(trial_dir, sweep):
        raise SweepError(f"{trial_dir}: trial {trial.name!r} is not finished ({sweep.episodes} episodes and its "
                         "tests); ship a finished trial")
    return folder, sweep, trial


def _tracking_estimates(folder: Path, done: list, scenario: str, eval_seed: int, reps: int):
    """(per-arm IQM estimates, P(X > Y) estimates) of the tracking rate on ``scenario`` over the
    finished trials of the sweep, as ``aggregate`` gives them for the capture rate (rliable, one
    task, the same bootstrap seed)."""
    import numpy as np

    from uavsim.app.stats.intervals import interval_estimates, probability_of_improvement

    by_arm: dict[str, list[float]] = {}
    for t in done:
        e = arms.load_eval(folder / t.name, scenario, eval_seed)
        if e is not None:
            by_arm.setdefault(t.arm or t.algo, []).append(arms.tracking(e))
    scores = {arm: np.asarray(v, dtype=float).reshape(-1, 1) for arm, v in by_arm.items()}
    if not scores:
        return {}, {}
    return interval_estimates(scores, reps=reps, seed=0), probability_of_improvement(scores, reps=reps, seed=0)


def _arm_lines(folder: Path, sweep, trial: Trial, reps: int) -> list[str]:
    """The card's 'across seeds' section: the arm's IQM over its finished seeds per test map, of
    the capture rate and of the tracking rate, and where each lies against the paper's figure."""
    _, done = arms.finished_trials(folder)
    arm = [t for t in done if (t.arm or t.algo) == (trial.arm or trial.algo)]
    name = trial.arm or trial.algo
    eval_seed = int((sweep.evaluate or {}).get("seed", 12345))
    lines = ["", f"## Its arm across seeds (`{name}`: {len(arm)} of "
             f"{sum((t.arm or t.algo) == name for t in sweep.trials)} seeds finished)", ""]
    stats = poi = None
    try:
        from uavsim.app.stats.report import aggregate

        result = aggregate([folder / t.name for t in done], reps=reps, seed=0, tasks=[task for _, task in arms.TASKS])
        stats, poi = result["stats"], result["poi"]
    except ImportError as exc:
        lines += [f"(rliable is not installed, so no intervals: {exc}; `pip install -e .[sweep]`.)", ""]
    lines += [f"This agent is seed {trial.seed} of the arm. Each row gives the arm's capture rate and tracking rate "
              f"over its seeds (the IQM with its 95 % stratified-bootstrap interval, rliable, {reps} replications) "
              "beside this seed's own rates and the paper's figure.", "",
              "| test map | seeds | capture rate: arm IQM [95 % CI] | this seed | tracking rate: arm IQM [95 % CI] "
              "| this seed | paper |", "|---|---|---|---|---|---|---|"]
    baseline = next((t.arm or t.algo for t in done if t.algo == "td3"), None)
    verdicts = []
    for scenario, task in arms.TASKS:
        own = arms.load_eval(folder / trial.name, scenario, eval_seed)
        if own is None:
            continue
        evals = arms.arm_evals(folder, arm, scenario, eval_seed)
        captures = [arms.capture(e) for e in evals]
        trackings = [arms.tracking(e) for e in evals]
        est = (stats or {}).get(task, {}).get(name)
        t_stats, t_poi = _tracking_estimates(folder, done, scenario, eval_seed, reps) if stats is not None else ({}, {})
        t_est = t_stats.get(name)
        own_capture, own_tracking = arms.capture(own), arms.tracking(own)
        figure = arms.paper_figure(trial.algo, scenario)
        lines.append(f"| {scenario} | {len(arm)} | {arms.arm_cell(est, captures)} | {pct(own_capture)} | "
                     f"{arms.arm_cell(t_est, trackings)} | {pct(own_tracking)} | {figure} |")
        threshold = arms.paper_threshold(figure)
        if len(arm) >= arms.MIN_SEEDS and threshold is not None:
            said = []
            for rate, e, pairs in (("capture rate", est, poi and poi.get(task)), ("tracking rate", t_est, t_poi)):
                if e is None:
                    continue
                text = f"its {rate}'s interval {arms.interval_against(e['iqm'].low, e['iqm'].high, threshold)}"
                p = (pairs or {}).get((name, baseline)) if baseline and baseline != name else None
                if p is not None:
                    text += (f" and against {baseline} it is {arms.improvement_order(p.low, p.high)} "
                             f"(P = {p.point:.2f} [{p.low:.2f}, {p.high:.2f}])")
                said.append(text)
            if said:
                verdicts.append(f"on {scenario} ({figure}) " + "; ".join(said))
    if verdicts:
        lines += ["", "Against the paper: " + "; ".join(verdicts) + "."]
    elif len(arm) < arms.MIN_SEEDS:
        lines += ["", f"With fewer than {arms.MIN_SEEDS} seeds the arm's figures are provisional: they do not yet say "
                  "how much seeds vary."]
    return lines


def model_card(trial_dir: str | os.PathLike, *, reps: int = 2000, shipped_as: str | os.PathLike | None = None) -> str:
    """The MODEL_CARD.md text of a finished sweep trial (``cards.model_card`` with the trial's
    command and its arm across seeds); ``shipped_as``: the agent's folder, named on the card
    with its old names (aliases.json)."""
    trial_dir = Path(trial_dir)
    folder, sweep, trial = _find_trial(trial_dir)
    config = json.loads((trial_dir / "config.json").read_text())
    summary = training_summary(trial_dir)
    scenario = config.get("scenario") or trial.scenario or "?"
    lidar = config.get("scenario_dict", {}).get("lidar", {})
    settings = arms.arm_settings(trial)
    title = (f"{trial.algo.upper()} pursuer, trained on the {Path(str(scenario)).stem} map — study arm "
             f"{trial.arm or trial.algo}: " + (settings.split(" ", 1)[1] if " " in settings else "the algorithm's defaults"))
    about = ["Actor network only, as written by `agents.export_actor` from the trial's final checkpoint (no checkpoint "
             "picking); load it with `agents.load_policy(\"actor.pt\")` or pass it to `uavsim evaluate` / `uavsim record`."]
    training = [
        f"- sweep trial: `{trial.name}` of sweep `{sweep.name}` (`{_shown_path(str(trial_dir.resolve()))}`: config.json, metrics.csv, "
        "checkpoint.pt and its test files)",
        f"- command (the same run outside the sweep): `{train_command(trial, sweep.episodes)}`",
        f"- scenario: `{scenario if str(scenario).endswith('.json') else f'scenarios/{scenario}.json'}`; "
        f"lidar noise: {'on' if lidar.get('noise') else 'off'}"
        + ("; the lidar sees the arena walls" if lidar.get("detect_walls") else ""),  # as the other cards say it
        f"- seed: {trial.seed}; episodes: {summary['episodes']}; env steps: {summary['total_steps']:,}",
        f"- wall-clock (the trainer's clock): {summary['wall_time_s'] / 60:.1f} min on a CPU core "
        f"({platform.processor() or platform.machine()})",
    ]
    eval_seed = int((sweep.evaluate or {}).get("seed", 12345))
    found = sorted(trial_dir.glob(f"eval-*-s{eval_seed}.json"))
    order = [Path(str(s)).stem for s in (sweep.evaluate or {}).get("scenarios", ())]
    labels = sorted((p.name[len("eval-"):-len(f"-s{eval_seed}.json")] for p in found),
                    key=lambda lb: (order.index(lb) if lb in order else len(order), lb))
    evals = {lb: json.loads((trial_dir / f"eval-{lb}-s{eval_seed}.json").read_text()) for lb in labels}
    return cards.model_card(title, about, training, summary=summary, config=config, evals=evals, eval_seed=eval_seed,
                            empty="(no test files)", shipped_as=None if shipped_as is None else Path(shipped_as),
                            sections=_arm_lines(folder, sweep, trial, reps))


def ship(trial_dir: str | os.PathLike, out: str | os.PathLike, *, reps: int = 2000) -> Path:
    """Write ``out/actor.pt`` and ``out/MODEL_CARD.md`` for a finished trial; returns ``out``.
    Refuses (SweepError) when ``out`` already holds an agent."""
    import agents
    from agents.fileio import atomic_write_text

    trial_dir, out = Path(trial_dir), Path(out)
    card = model_card(trial_dir, reps=reps, shipped_as=out)  # checks the trial before anything is written
    held = [p.name for p in (out / "actor.pt", out / "checkpoint.pt", out / CARD) if p.exists()]
    if held:
        raise SweepError(f"{out}: already holds {', '.join(held)}; move that agent to its own name first "
                         f"(e.g. git mv {out} {out.parent / (out.name + '-old')}), then ship")
    out.mkdir(parents=True, exist_ok=True)
    agents.export_actor(trial_dir / "checkpoint.pt", out / "actor.pt")  # written atomically
    atomic_write_text(out / CARD, card)
    return out
