"""A sweep's constants and types (its trials, the sweep), and what a trial's settings give."""
from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any


SWEEPS_ROOT = Path("runs") / "sweeps"
SPEC_FILE = "sweep.json"
"""The sweep file as given, copied into the sweep folder (what ``--resume`` reads)."""
LAUNCH_FILE = "launch.json"
"""The resources the sweep was started with (``--resume`` reuses them)."""
TUNE_DIR = "tune"
SUMMARY_CSV, SUMMARY_MD = "summary.csv", "summary.md"
DEFAULT_ENV_ID = "uavsim/Pursuit-v0"

TOP_KEYS = ("name", "episodes", "checkpoint_every", "base", "arms", "grid", "evaluate", "resources",
            "tensorboard", "description")
SETTING_KEYS = ("algo", "seed", "scenario", "noise", "env", "agent", "env_id")
ARM_KEYS = ("name",) + SETTING_KEYS
EVALUATE_KEYS = ("scenarios", "episodes", "seed", "noise")
RESOURCE_KEYS = ("cpus_per_trial", "max_concurrent")
SCALAR_TYPES = {"algo": str, "seed": int, "scenario": str, "noise": bool, "env_id": str}
"""The type of each single-valued setting."""
NAME_OK = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.+=-]*$")
"""A sweep's or an arm's name: it names folders, so letters, digits and ``_.+=-`` only."""


class SweepError(ValueError):
    """A sweep file that cannot be run; the message names the file and the JSON path."""

# --------------------------------------------------------------------------- the sweep file
@dataclass(frozen=True)
class Trial:
    """One training run of a sweep: its folder name, its arm (name without the seed) and settings."""

    name: str
    arm: str
    algo: str
    seed: int
    scenario: str | None
    noise: bool | None
    """None: the scenario's own setting."""
    env: dict[str, Any]
    agent: dict[str, Any]
    env_id: str

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "arm": self.arm, "algo": self.algo, "seed": self.seed, "scenario": self.scenario,
                "noise": self.noise, "env": dict(self.env), "agent": dict(self.agent), "env_id": self.env_id}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "Trial":
        return cls(**{k: d[k] for k in ("name", "arm", "algo", "seed", "scenario", "noise", "env", "agent", "env_id")})


@dataclass(frozen=True)
class Sweep:
    name: str
    episodes: int
    checkpoint_every: int
    trials: tuple[Trial, ...]
    evaluate: dict[str, Any] | None
    cpus_per_trial: float
    max_concurrent: int | None
    tensorboard: bool
    spec: dict[str, Any] = field(repr=False)
    """The file's JSON, scenario paths made absolute (what the sweep folder keeps)."""


def trial_scenario(t: Trial):
    """The trial's scenario with its env settings applied (what its env is built from)."""
    from uavsim.scenario import load_scenario

    return load_scenario(t.scenario, **trial_settings(t))


def trial_settings(t: Trial) -> dict[str, Any]:
    """The env settings the trial gives (``noise`` only when the sweep sets it)."""
    return {**({} if t.noise is None else {"noise": t.noise}), **t.env}


def agent_config(t: Trial, scenario: Any = None):
    """The trial's agent config; ``timeout_mode: fail`` without a ``timeout_penalty`` gets the
    scenario's k_T (Eq. 10's failure reward), as ``uavsim train`` does."""
    import agents

    values = dict(t.agent)
    if values.get("timeout_mode") == "fail" and values.get("timeout_penalty") is None and scenario is not None:
        values["timeout_penalty"] = float(scenario.reward.k_T)
    return agents.make_config(t.algo, values)
