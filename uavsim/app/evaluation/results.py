"""An evaluation's result: outcome rates, mean steps, path length; its rates and its result file.

It knows the UAV env's outcomes (``info["outcome"]``); on any other Gymnasium env an episode
without one counts as "timeout" when truncated and "terminated" otherwise, and the path length
is None. ``uavsim.app.evaluation.batched`` runs the episodes (``evaluate_batched``, and its
one-env reference ``evaluate_sequential``, both with the protocol ``SEEDING``) and summarizes
them into an ``EvaluationResult``.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

from uavsim.params import OUTCOMES


@dataclass
class EvaluationResult:
    episodes: int
    seed: int
    success_rate: float
    """captured (info["is_success"]) / episodes: the capture rate, under its older name."""
    capture_rate: float
    """Share of the episodes that end captured (``success_rate``'s value)."""
    tracking_rate: float
    """1 - collision rate - out-of-bounds rate: the share of episodes that end without a failure
    (captured, or still tracking at the time limit); docs/MODEL.md says why both are reported."""
    collision_rate: float
    out_of_bounds_rate: float
    timeout_rate: float
    mean_steps: float
    mean_return: float
    mean_path_length: float | None
    """Mean over episodes of the summed pursuer step lengths |p_t - p_(t-1)|; None without info["pursuer"]."""
    outcomes: dict[str, int] = field(default_factory=dict)
    """Episodes per outcome (UAV outcomes always listed, others as they occur)."""
    meta: dict[str, Any] = field(default_factory=dict)
    """What was evaluated (checkpoint, scenario, noise, env id)."""
    per_episode: dict[str, Any] | None = None
    """Each episode in episode order: ``{"outcomes": "ccxt...", "steps": [int, ...]}``, one letter
    per episode (``OUTCOME_LETTERS``), so that a re-run can say which episodes differ."""

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


OUTCOME_LETTERS = {"captured": "c", "collision": "x", "out_of_bounds": "o", "timeout": "t", "terminated": "e"}
"""The letter of each outcome in ``per_episode["outcomes"]`` ("terminated": a non-UAV env's
episode that ended before its time limit); any other outcome is written "?"."""
LETTER_OUTCOMES = {letter: outcome for outcome, letter in OUTCOME_LETTERS.items()}


FAILURES = ("collision", "out_of_bounds")
"""The outcomes that end a turn as a failure (the paper's Sec. 5.1: a collision or a border crossing)."""


def tracking_rate(outcomes: dict[str, int], episodes: int) -> float:
    """1 - (collision + out of bounds) / episodes, from outcome counts."""
    if episodes < 1:
        raise ValueError(f"episodes: must be >= 1, got {episodes}")
    return 1.0 - sum(int(outcomes.get(o, 0)) for o in FAILURES) / episodes


def rates_of(result: dict[str, Any]) -> tuple[float, float]:
    """(capture rate, tracking rate) of an eval JSON (``EvaluationResult.to_dict``), also one
    written before ``tracking_rate`` was recorded: tracking from its outcome counts when it has
    them, else from its collision and out-of-bounds rates. ``KeyError``/``TypeError``/``ValueError``
    when the file has neither."""
    capture = float(result["capture_rate"] if "capture_rate" in result else result["success_rate"])
    outcomes, episodes = result.get("outcomes"), result.get("episodes")
    if isinstance(outcomes, dict) and isinstance(episodes, int) and episodes > 0 \
            and sum(int(v) for v in outcomes.values()) == episodes:
        return capture, tracking_rate(outcomes, episodes)
    if "tracking_rate" in result:
        return capture, float(result["tracking_rate"])
    return capture, 1.0 - float(result["collision_rate"]) - float(result["out_of_bounds_rate"])


def format_rates(capture: float, tracking: float) -> str:
    """The two rates as the team prints them: ``capture rate 96.8 %  tracking rate 99.3 %``."""
    return f"capture rate {100 * capture:.1f} %  tracking rate {100 * tracking:.1f} %"


SEEDING = "per-episode seed+i"
"""The evaluation protocol, recorded in every result: episode i is reset with ``seed + i``, so an
episode's outcome depends only on (policy, env settings, seed + i), whichever path ran it."""


def numpy_actor(policy):
    """``agents.load_policy``'s policy as ``agents.numpy_policy.NumpyPolicy``, whose batched rows
    equal its single calls, so the batched and the sequential path (and the diagnosis) fly the
    same episodes; a policy it cannot convert is returned as it is."""
    from agents.numpy_policy import NumpyPolicy

    try:
        return NumpyPolicy.from_policy(policy)
    except (AttributeError, TypeError, ValueError):
        return policy


def pct(x: float | None) -> str:
    """A rate as every table and card prints it: ``0.9876`` -> ``98.8 %``; ``—`` for none."""
    return "—" if x is None else f"{100 * x:.1f} %"


def format_table(result: EvaluationResult) -> str:
    rows = [("episodes", f"{result.episodes}"), ("capture rate", pct(result.capture_rate)),
            ("tracking rate", f"{pct(result.tracking_rate)}  (1 - collision - out of bounds)"),
            ("collision rate", pct(result.collision_rate)), ("out-of-bounds rate", pct(result.out_of_bounds_rate)),
            ("timeout rate", pct(result.timeout_rate)), ("mean steps", f"{result.mean_steps:.1f}"),
            ("mean path length", "n/a" if result.mean_path_length is None else f"{result.mean_path_length:.1f}"),
            ("mean return", f"{result.mean_return:.2f}")]
    for outcome, count in result.outcomes.items():
        if outcome not in OUTCOMES:
            rows.append((f"outcome {outcome}", str(count)))
    width = max(len(k) for k, _ in rows)
    return "\n".join(f"{k:<{width}}  {v}" for k, v in rows)


# ---------------------------------------------------------------------------- result files
SETTING_KEYS = ("env_id", "scenario_hash", "noise", "env_settings")
"""What in an eval JSON's meta decides its episodes, with the file's ``episodes`` and ``seed``
(``scenario_hash`` covers the map's content after every override: noise, ``--env-kwargs``)."""


def result_settings(result: dict[str, Any]) -> dict[str, Any]:
    """The settings an eval JSON (``EvaluationResult.to_dict``) was made with, for comparing two."""
    meta = result.get("meta") if isinstance(result.get("meta"), dict) else {}
    return {"episodes": result.get("episodes"), "seed": result.get("seed"),
            **{k: meta.get(k) for k in SETTING_KEYS}}


def settings_digest(settings: dict[str, Any]) -> str:
    """A short hash (8 hex digits) of ``result_settings``: the same settings, the same digest."""
    import hashlib
    import json

    text = json.dumps(settings, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:8]


def settings_name(path, settings: dict[str, Any]):
    """``path`` (``results/eval-RUN-MAP-sSEED.json``) with the episodes and ``settings_digest``
    added: ``eval-RUN-MAP-sSEED-nEPISODES-DIGEST.json``, so that results of other settings (another
    map of the same name, noise, env kwargs, episodes, seed) get other names."""
    from pathlib import Path

    path = Path(path)
    return path.with_name(f"{path.stem}-n{settings['episodes']}-{settings_digest(settings)}{path.suffix}")


def _same_checkpoint(theirs: Any, ours: Any, folder) -> bool:
    """Whether a result's recorded checkpoint is ``ours``: read from the working directory, or
    from the result's own folder (where a sweep's results name their run's checkpoint)."""
    from pathlib import Path

    if theirs is None or ours is None:
        return theirs == ours
    mine = Path(str(ours)).resolve()
    return any(p.resolve() == mine for p in (Path(str(theirs)), Path(folder) / str(theirs)))


def check_overwrite(path, settings: dict[str, Any], checkpoint: Any = None, *, flag: str = "--overwrite") -> None:
    """``ValueError`` when ``path`` holds a result made with other settings (or another checkpoint,
    or that is no eval result): overwriting it would lose that result without a word. A result
    with the same settings and checkpoint may be replaced (the same command run again)."""
    import json
    from pathlib import Path

    path = Path(path)
    if not path.exists():
        return
    try:
        theirs = json.loads(path.read_text(encoding="utf-8"))
        if not isinstance(theirs, dict):
            raise ValueError("not a JSON object")
    except (OSError, ValueError) as exc:
        raise ValueError(f"{path}: exists and is not a result file ({exc}); give another --out, or {flag} "
                         "to replace it") from None
    old = result_settings(theirs)
    diffs = [f"{k} {old.get(k)!r} there, {settings.get(k)!r} now" for k in settings if old.get(k) != settings.get(k)]
    recorded = (theirs.get("meta") or {}).get("checkpoint") if isinstance(theirs.get("meta"), dict) else None
    if checkpoint is not None and not _same_checkpoint(recorded, checkpoint, path.parent):
        diffs.insert(0, f"checkpoint {recorded!r} there, {str(checkpoint)!r} now")
    if diffs:
        raise ValueError(f"{path}: holds a result of other settings ({'; '.join(diffs)}); give another --out, "
                         f"or {flag} to replace it")
