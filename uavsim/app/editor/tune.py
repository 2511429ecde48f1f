"""Fine-tuning an agent on the map being edited (the editor's ``t``): ``uavsim train --init-from``
started in the background, so the editor stays open and closing it does not stop the run.

The run starts from the flown model when it can be fine-tuned (a run folder or checkpoint, or a
shipped model with ``networks.pt``), else from the recommended one, with ``--init-from``'s
fine-tuning settings (``agents.warmstart.FINETUNE_DEFAULTS``). Measured, those keep the maps the
agent knew and gain a few points on the new map, short of 95 % on a dense one (docs/RESULTS.md,
finding 7), so the editor says to test the result where it offers it.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any, NamedTuple

from uavsim.app.zoo.catalog import RECOMMENDED

from .fly import SCRIPTED

FINETUNE_SOURCE = "mptd3-kT30-walls-simple"
"""What ``t`` fine-tunes when the agent flown has no critics or flies with the memory guide: the
agent whose fine-tuning was measured (RESULTS finding 7), without the guide, which slows training."""
GUIDED = (RECOMMENDED, "mptd3-kT30-walls-guided-dense-softobs", "mptd3-kT30-walls-guided-dense", "mptd3-kT30-walls-guided")
"""The shipped agents flown with the memory guide (``t`` fine-tunes ``FINETUNE_SOURCE`` for them)."""

EPISODES = 300
"""Episodes of an editor's fine-tune (15 trainer minutes on a 38-circle map in docs/RESULTS.md)."""
CAVEAT = ("measured so far, fine-tuning kept the maps the agent knew and gained a few points on a dense new map, "
          "short of 95 % (docs/RESULTS.md, finding 7): test before you use it")
"""The one line that goes with every offer."""


class FineTune(NamedTuple):
    """A fine-tune the editor started."""

    argv: list
    """The ``uavsim`` arguments (after ``python -m uavsim``)."""
    source: str
    scenario: str
    out: Path
    log: Path
    process: Any
    """What ``launch`` returned (a ``subprocess.Popen``)."""

    def state(self) -> str:
        """Whether it runs ("running (pid N)") or how it exited."""
        code = self.process.poll()
        pid = self.process.pid
        return f"running (pid {pid})" if code is None else f"exited with code {code} (pid {pid})"

    def lines(self) -> list[str]:
        """What to do with it: the command, the log, how to resume it and to test it."""
        return [f"command: {shell(['uavsim', *self.argv])}",
                f"log: {self.log}",
                f"if it stops: uavsim train --resume {self.out} (closing the editor does not stop it)",
                f"test it: uavsim evaluate {self.out / 'checkpoint.pt'} --scenario {self.scenario}  "
                f"(before: uavsim evaluate {self.source} --scenario {self.scenario})"]


def shell(argv: list[str]) -> str:
    """``argv`` as a command line to copy."""
    import shlex

    return " ".join(shlex.quote(a) for a in argv)


def source_for(model: str) -> tuple[str, str]:
    """What to fine-tune when ``model`` is the one flown: (``--init-from`` value, a note saying why
    it is not ``model``, or "")."""
    from agents.checkpoint import CheckpointError
    from agents.warmstart import find_source, source_networks

    if model in GUIDED:
        return FINETUNE_SOURCE, (f"{model} flies with the memory guide, which slows training; fine-tuning "
                                 f"was measured from {FINETUNE_SOURCE}")
    if model not in SCRIPTED:
        try:
            source_networks(find_source(model))
            return model, ""
        except (FileNotFoundError, CheckpointError, ValueError, OSError):
            pass
    return FINETUNE_SOURCE, f"{model} has no critics to fine-tune"


def scenario_arg(path: Path) -> str:
    """``path`` as ``--scenario`` takes it: a bare name without ``.json`` would be a bundled map."""
    text = str(path)
    if not text.endswith(".json") and "/" not in text and os.sep not in text:
        return f".{os.sep}{text}"
    return text


def run_dir(map_path: Path, runs: Path = Path("runs")) -> Path:
    """Where the fine-tune of ``map_path`` goes: ``runs/<map-stem>-finetune``."""
    return Path(runs) / f"{Path(map_path).name.split('.')[0]}-finetune"


def command(source: str, scenario: str, out: Path, episodes: int = EPISODES,
            env_kwargs: dict[str, Any] | None = None) -> list[str]:
    """The ``uavsim train`` arguments of a fine-tune; ``env_kwargs``: the flights' ``--env-kwargs``,
    so the run trains with the sensor and reward it was flown with."""
    argv = ["train", "--init-from", source, "--scenario", scenario, "--episodes", str(episodes), "--out", str(out)]
    if env_kwargs:
        argv += ["--env-kwargs", *(f"{k}={json.dumps(v)}" for k, v in env_kwargs.items())]
    return argv


def launch(argv: list[str], log: Path):
    """Start ``python -m uavsim ARGV`` in its own session (it outlives the editor), its output to
    ``log``; the ``subprocess.Popen``. The one place that starts a process (tests replace it)."""
    log.parent.mkdir(parents=True, exist_ok=True)
    with open(log, "wb") as out:
        return subprocess.Popen([sys.executable, "-m", "uavsim", *argv], stdin=subprocess.DEVNULL, stdout=out,
                                stderr=subprocess.STDOUT, start_new_session=True)


def exists_note(out: Path) -> str:
    """What to say when the fine-tune's run folder ``out`` is already there (it is never overwritten)."""
    return (f"{out} already exists: continue that run with uavsim train --resume {out}, or move it away "
            "and press t again")


def start(model: str, map_path: Path, out: Path, *, episodes: int = EPISODES,
          env_kwargs: dict[str, Any] | None = None) -> tuple[FineTune, str]:
    """Start fine-tuning on the saved map ``map_path`` into the new run folder ``out``
    (``run_dir``): (the ``FineTune``, a line saying what started)."""
    source, why = source_for(model)
    scenario = scenario_arg(map_path)
    argv = command(source, scenario, out, episodes, env_kwargs)
    log = out.with_name(out.name + ".log")
    job = FineTune(argv, source, scenario, out, log, launch(argv, log))
    return job, (f"fine-tuning {source} on {scenario} ({episodes} episodes) in the background -> {out}, log {log}"
                 + (f" ({why})" if why else ""))
