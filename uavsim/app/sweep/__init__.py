"""Sweeps: many ordinary training runs over a grid of settings, scheduled by Ray Tune.

A sweep file (JSON) names the settings of its trials and their budget::

    {
      "name": "study",                       # the folder runs/sweeps/NAME/ (default: the file's stem)
      "episodes": 2000,                      # budget: episodes per trial
      "checkpoint_every": 50,                # optional (default 50): what a resume can lose at most
      "base": {"scenario": "simple"},        # optional: settings of every trial
      "arms": [                              # optional: named settings, each crossed with the grid
        {"name": "td3", "algo": "td3"},
        {"name": "mptd3-norm", "algo": "mptd3", "agent": {"grad_clip_mode": "norm"}}
      ],
      "grid": {"seed": [0, 1, 2], "env": {"capture_radius": [5, 10]}},   # optional: lists, crossed
      "evaluate": {"scenarios": ["simple", "complex"], "episodes": 1000, "seed": 12345},  # optional
      "resources": {"cpus_per_trial": 1, "max_concurrent": null},       # optional
      "tensorboard": true                    # optional (default true), as ``uavsim train``
    }

A *setting* has the keys ``algo`` (td3 | mptd3), ``seed``, ``scenario`` (bundled name or JSON
path, relative to the sweep file), ``noise``, ``env`` (the env's flat overrides, e.g.
``detect_walls``, ``k_T``, ``max_steps``), ``agent`` (agent config keys) and ``env_id`` (another
Gymnasium env). ``grid`` has the same shape with a non-empty list at every leaf; a trial is one
arm merged over ``base`` and one point of the grid's cross product. Errors name the file and the
JSON path (``study.json: grid.agent.batch_sise: unknown mptd3 config key``).

Each trial is the ordinary training run (``agents.train``) in ``runs/sweeps/NAME/TRIAL/`` with
the usual files (config.json, metrics.csv, checkpoint.pt, ...), named by its settings
(``ARM-s0``, or ``mptd3-batch_size128-s0`` without arms), and reports every episode to Tune.
Tune's own bookkeeping lives in ``runs/sweeps/NAME/tune/``. A trial resumes from its run
folder's checkpoint, so a sweep killed at any moment continues with ``uavsim sweep --resume
DIR`` and loses at most the episodes since each trial's last checkpoint. After each fit,
``summary.csv`` and ``summary.md`` list every trial (settings, progress, success).

Ray is imported inside the functions only: ``import uavsim.app.sweep`` stays Ray-free, so the
validation and the summary work without the ``sweep`` extra installed.
"""
from __future__ import annotations

from uavsim.app.sweep.model import (  # noqa: F401
    SWEEPS_ROOT,
    SPEC_FILE,
    LAUNCH_FILE,
    TUNE_DIR,
    SUMMARY_CSV,
    SUMMARY_MD,
    DEFAULT_ENV_ID,
    SUCCESS_WINDOW,
    TOP_KEYS,
    SETTING_KEYS,
    ARM_KEYS,
    EVALUATE_KEYS,
    RESOURCE_KEYS,
    _SCALAR_TYPES,
    _NAME_OK,
    SweepError,
    Trial,
    Sweep,
    trial_settings,
    _load_scenario,
    agent_config,
)
from uavsim.app.sweep.spec import (  # noqa: F401
    load_sweep,
    _unknown,
    _close,
    _int,
    _scenario_path,
    _check_value,
    _check_setting,
    _grid_axes,
    _axis,
    _check_evaluate,
    _merge,
    _fmt_value,
    _expand,
    _origins,
    _check_trials,
    _penalty_placeholder,
    _read_spec,
    _check_names,
    _check_agent_keys,
)
from uavsim.app.sweep.trials import (  # noqa: F401
    trial_env,
    EpisodeReporter,
    run_trial,
    LOCK_FILE,
    LOCK_WAIT_S,
    _run_lock,
    _run_trial,
    eval_files,
    evaluate_trial,
    _tune_trainable,
    _trial_name,
)
from uavsim.app.sweep.runner import (  # noqa: F401
    sweep_dir_for,
    run_sweep,
    resume_sweep,
    _fit,
)
from uavsim.app.sweep.summary import (  # noqa: F401
    _trial_finished,
    _episodes_done,
    _metric_rows,
    SUMMARY_COLUMNS,
    summary_rows,
    write_summary,
    _shown_path,
    _cell,
)
