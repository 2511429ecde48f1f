"""Running and resuming a sweep on Ray Tune (in-process or on a cluster at ``--address``)."""
from __future__ import annotations

import difflib
import json
import os
import shutil
import sys
from pathlib import Path
from typing import Any, Sequence

from agents.fileio import atomic_write_json

from uavsim.app.sweep.model import SWEEPS_ROOT, SPEC_FILE, LAUNCH_FILE, TUNE_DIR, SweepError, Sweep
from uavsim.app.sweep.spec import load_sweep
from uavsim.app.sweep.trials import TRIAL_NAMER, TUNE_TRAINABLE
from uavsim.app.sweep.summary import trial_finished, write_summary


# --------------------------------------------------------------------------- the driver
def sweep_dir_for(sweep: Sweep, root: str | os.PathLike = SWEEPS_ROOT) -> Path:
    return (Path(root) / sweep.name).resolve()


def run_sweep(source: str | os.PathLike | dict[str, Any], *, root: str | os.PathLike = SWEEPS_ROOT,
              address: str | None = None, num_cpus: int | None = None, cpus_per_trial: float | None = None,
              max_concurrent: int | None = None, verbose: int = 1, only: Sequence[str] | None = None) -> Path:
    """Run every trial of a sweep file (or those named in ``only``) on Ray Tune; returns the sweep folder.

    ``address``: an existing Ray cluster (``ray.init(address=...)``; ``"auto"`` finds a local
    one); without it Ray starts in this process with ``num_cpus`` (default: all cores). Flags
    left None take the sweep file's ``resources``.
    """
    sweep = load_sweep(source)
    out = sweep_dir_for(sweep, root)
    if (out / SPEC_FILE).exists():
        raise SweepError(f"{out}: already holds sweep {sweep.name!r}; resume it with: uavsim sweep --resume {out}")
    out.mkdir(parents=True, exist_ok=True)
    launch = {"cpus_per_trial": cpus_per_trial or sweep.cpus_per_trial,
              "max_concurrent": max_concurrent or sweep.max_concurrent}
    atomic_write_json(out / SPEC_FILE, sweep.spec)
    atomic_write_json(out / LAUNCH_FILE, launch)
    _fit(sweep, out, address=address, num_cpus=num_cpus, restore=False, verbose=verbose, only=only, **launch)
    return out


def resume_sweep(sweep_dir: str | os.PathLike, *, address: str | None = None, num_cpus: int | None = None,
                 cpus_per_trial: float | None = None, max_concurrent: int | None = None, verbose: int = 1,
                 only: Sequence[str] | None = None) -> Path:
    """Continue a sweep after any interruption: finished trials stay, the rest (or those named in
    ``only``) resume from their checkpoints."""
    out = Path(sweep_dir).resolve()
    if not (out / SPEC_FILE).is_file() or not (out / LAUNCH_FILE).is_file():
        raise SweepError(f"--resume {sweep_dir}: no {SPEC_FILE} and {LAUNCH_FILE} there "
                         "(not a sweep folder that uavsim sweep made)")
    sweep = load_sweep(out / SPEC_FILE)
    if sweep.name != out.name:
        sweep = load_sweep({**sweep.spec, "name": out.name}, label=str(out / SPEC_FILE))
    launch = {"cpus_per_trial": sweep.cpus_per_trial, "max_concurrent": sweep.max_concurrent}
    launch.update(json.loads((out / LAUNCH_FILE).read_text()))
    if cpus_per_trial:
        launch["cpus_per_trial"] = cpus_per_trial
    if max_concurrent:
        launch["max_concurrent"] = max_concurrent
    _fit(sweep, out, address=address, num_cpus=num_cpus, restore=True, verbose=verbose, only=only, **launch)
    return out


def select_trials(sweep: Sweep, only: Sequence[str] | None) -> list:
    """The trials named in ``only`` (all when None), in the sweep's order; an unknown name is a
    ``SweepError`` with the closest names."""
    if not only:
        return list(sweep.trials)
    names = [t.name for t in sweep.trials]
    for name in only:
        if name not in names:
            close = difflib.get_close_matches(name, names, n=3)
            hint = f"; did you mean {', '.join(close)}?" if close else f"; its trials: {', '.join(names)}"
            raise SweepError(f"--only {name}: no such trial in sweep {sweep.name!r}{hint}")
    return [t for t in sweep.trials if t.name in set(only)]


def _fit(sweep: Sweep, out: Path, *, address: str | None, num_cpus: int | None, restore: bool,
         cpus_per_trial: float, max_concurrent: int | None, verbose: int, only: Sequence[str] | None = None) -> None:
    import ray
    from ray import tune

    chosen = select_trials(sweep, only)
    todo = [t for t in chosen if not trial_finished(out / t.name, sweep)]
    if not todo:
        print(f"{out}: all {len(chosen)} {'chosen ' if only else ''}trials finished", file=sys.stderr)
        write_summary(out, sweep)
        return
    started_ray = not ray.is_initialized()
    if started_ray:
        if address:
            ray.init(address=address, log_to_driver=verbose > 1)
        else:
            ray.init(num_cpus=num_cpus or os.cpu_count() or 1, include_dashboard=False, log_to_driver=verbose > 1)
    try:
        trainable = tune.with_resources(TUNE_TRAINABLE, {"cpu": cpus_per_trial})
        # a chosen subset runs under Tune state of its own, started afresh (its run folders still resume)
        tune_name = TUNE_DIR if not only else f"{TUNE_DIR}-only"
        tune_path = out / tune_name
        if only:
            shutil.rmtree(tune_path, ignore_errors=True)
        if restore and not only and tune.Tuner.can_restore(str(tune_path)):
            tuner = tune.Tuner.restore(str(tune_path), trainable, resume_unfinished=True, resume_errored=True)
        else:
            if restore:  # killed before Tune saved its state: start over; run folders still resume
                shutil.rmtree(tune_path, ignore_errors=True)
            settings = {"dir": str(out), "name": sweep.name, "episodes": sweep.episodes,
                        "checkpoint_every": sweep.checkpoint_every, "evaluate": sweep.evaluate,
                        "tensorboard": sweep.tensorboard, "cpus_per_trial": cpus_per_trial}
            tuner = tune.Tuner(
                trainable,
                param_space={"trial": tune.grid_search([t.to_dict() for t in chosen]), "sweep": settings},
                tune_config=tune.TuneConfig(max_concurrent_trials=max_concurrent, trial_name_creator=TRIAL_NAMER,
                                            trial_dirname_creator=TRIAL_NAMER),
                run_config=tune.RunConfig(name=tune_name, storage_path=str(out), verbose=verbose,
                                          failure_config=tune.FailureConfig(max_failures=2)))
        results = tuner.fit()
        errors = [r for r in results if r.error is not None]
        for r in errors:
            print(f"uavsim: trial {r.config['trial']['name']} failed: {r.error}", file=sys.stderr)
    finally:
        if started_ray:
            ray.shutdown()
        write_summary(out, sweep)
