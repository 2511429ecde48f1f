"""Where the reproduction keeps its files in the checkout. The paths are relative to the
checkout, which ``tools/reproduce.py`` makes the current folder (``find_checkout``): the runs,
results and models it reads and writes are the checkout's own, wherever it lies."""
from __future__ import annotations

from pathlib import Path

from research.experiments import EXPERIMENTS

CHECKOUT_FILES = ("pyproject.toml", "uavsim/__init__.py", "tools/research/__init__.py")
"""What a folder holds when it is a uavsim checkout."""


class NotACheckout(RuntimeError):
    """The research scripts were started outside a uavsim checkout."""


def find_checkout(start: Path | None = None) -> Path:
    """The uavsim checkout that holds ``start`` (default: the current folder), ``start`` itself
    or a folder above it; NotACheckout when there is none."""
    here = (start or Path.cwd()).resolve()
    for folder in (here, *here.parents):
        if all((folder / name).is_file() for name in CHECKOUT_FILES):
            return folder
    raise NotACheckout(f"{here} is not inside a uavsim checkout (a folder with {', '.join(CHECKOUT_FILES)}): "
                       "run the research scripts inside the checkout (cd into it first)")


RUNS = Path("runs") / "repro"
RESULTS = Path("docs") / "results"
MODELS = Path("models")
STUDY = Path("runs") / "sweeps" / "study"
"""The study's committed sweep folder: TD3 and MPTD3's clipping readings over seeds
(tools/sweeps/study.json; docs/SWEEPS.md)."""
STUDY_EXTRA = Path("runs") / "sweeps" / "study-extra"
"""The study's optional arms (``tools/sweeps/study-extra.json``), reported with it."""
STUDY_CURVES = "curves-study"
"""Its learning curves' picture in RESULTS (docs/results/curves-study.png)."""
EVAL_SEED = 12345
"""Seed of the first evaluation episode: disjoint from the training seeds (0...)."""
DIAGNOSE_MAPS = (("simple", False), ("complex", True))
"""(map, exits too) of tools/diagnose_reward.py runs: timeouts dominate on simple, exits on complex."""


def study_folders() -> list[Path]:
    """The study's sweep folders that exist: the main one first, then the optional arms'."""
    return [f for f in (STUDY, STUDY_EXTRA) if f.exists()]


def rel(path: Path) -> str:
    """A path as the commands and result files record it: relative to the checkout (the current
    folder) when inside it."""
    path = Path(path)
    if not path.is_absolute():
        return str(path)
    return str(path.relative_to(Path.cwd())) if path.is_relative_to(Path.cwd()) else str(path)


def run_dir(name: str, seed: int) -> Path:
    """The run folder of an experiment's training seed: runs/repro/NAME-sSEED."""
    return RUNS / f"{name}-s{seed}"


def model_dir(name: str) -> Path:
    """The experiment's shipped agent under models/ (default NAME-simple: the training map)."""
    return MODELS / (EXPERIMENTS[name].model or f"{name}-simple")


def eval_grid(name: str) -> list[tuple[str, str, bool]]:
    """(map label, scenario, noise) of every test of an experiment: each test map, noise off and on."""
    return [(label, scenario, noise) for label, scenario in EXPERIMENTS[name].test_maps for noise in (False, True)]


def eval_path(name: str, seed: int, label: str, noise: bool) -> Path:
    """The committed result file of one test of an experiment's agent."""
    return RESULTS / f"eval-{name}-s{seed}-{label}{'-noise' if noise else ''}.json"


def diagnose_path(name: str, seed: int, label: str) -> Path:
    """The committed result file of the reward diagnosis of an experiment's agent on one map."""
    return RESULTS / f"diagnose-{name}-s{seed}-{label}.json"
