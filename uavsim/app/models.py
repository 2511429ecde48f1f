"""The shipped agents by name: ``uavsim evaluate mptd3-simple``, ``uavsim models``.

A model is a folder ``NAME/`` holding ``actor.pt`` (or a run's ``checkpoint.pt``) and a
``MODEL_CARD.md``. The lookup is ``agents.modelpath`` (one implementation, torch-free): the folders
of ``UAVSIM_MODEL_PATH`` (``os.pathsep``-separated), then the checkout's ``models/``, which this
module registers when imported (``agents.add_model_dir``) and which the ``agents.model_dirs`` entry
point (``shipped_model_dirs``) declares, so ``agents.load_policy("mptd3-simple")`` works in a fresh
interpreter too.

A command's CHECKPOINT argument is resolved by ``resolve``: an existing file is used as given;
otherwise a bare name (no directory part, no ``.pt``) is looked up as a model; an unknown name
fails with "did you mean", the list and the folders searched. ``load_policy`` below also reads a
Stable-Baselines3 model zip (``uavsim.app.sb3_interop``).
"""
from __future__ import annotations

import os
import re
from dataclasses import dataclass
from pathlib import Path

from agents import modelpath

MODEL_PATH_VAR = modelpath.MODEL_PATH_VAR
CHECKOUT_MODELS = Path(__file__).resolve().parents[2] / "models"
POLICY_FILES = modelpath.POLICY_FILES

RECOMMENDED = "mptd3-kT30-walls-simple"
"""The agent that flies best on maps a user draws: k_T = 30 and a lidar that sees the arena
walls (over 99.5 % on simple-walls and complex-walls, 1000 test episodes each; its model card)."""
PAPERS = "mptd3-value-simple"
"""The paper's setting as the model reads it (MPTD3, k_T = 10, walls invisible to the lidar, the
critic's gradient clipped element-wise: Sec. 4.3's words, the default). ``mptd3-simple`` is the
same but for clipping by total norm, the first reading; the study (docs/RESULTS.md) found that
neither reaches the paper's figures on simple, so neither name was changed (the issue's rule)."""


def shipped_model_dirs() -> list[Path]:
    """The folders of the agents shipped with uavsim (the ``agents.model_dirs`` entry point)."""
    return [CHECKOUT_MODELS]


modelpath.add_model_dir(CHECKOUT_MODELS)

model_dirs = modelpath.model_dirs
model_names = modelpath.model_names
find = modelpath.find_model
looks_like_name = modelpath.looks_like_name


def unknown_model_message(name: str) -> str:
    return modelpath.unknown_model_message(name, see="; see 'uavsim models'")


def resolve(policy: str | os.PathLike) -> str | os.PathLike:
    """``policy`` as given when it exists or looks like a path; the model's file for a model
    name; ``ValueError`` ("did you mean", the names, the folders searched) for a name that is neither."""
    return modelpath.resolve(policy, see="; see 'uavsim models'")


def load_policy(policy: str | os.PathLike):
    """``agents.load_policy`` that also takes a model name (``load_policy("mptd3-simple")``) and a
    Stable-Baselines3 model zip (``uavsim.app.sb3_interop.SB3Policy``)."""
    from uavsim.app import sb3_interop

    path = resolve(policy)
    if sb3_interop.is_sb3_zip(path):
        return sb3_interop.load(path)
    import agents

    return agents.load_policy(path)


def check_spaces(path: str | os.PathLike, policy, env) -> None:
    """A Stable-Baselines3 model's observation and action spaces against ``env``'s (``ValueError``
    naming ``path``); nothing to check for this package's own policies (``runs.check_policy_fits``)."""
    from uavsim.app import sb3_interop

    if isinstance(policy, sb3_interop.SB3Policy):
        sb3_interop.check_spaces(path, policy, env)


# ---------------------------------------------------------------------------- model cards
@dataclass(frozen=True)
class ModelInfo:
    name: str
    path: Path
    title: str
    """The card's heading."""
    scenario: str
    """The training map (file) and its lidar noise, as the card says."""
    rates: list[tuple[str, str]]
    """(test map, success rate) from the card's evaluation table."""

    def line(self) -> str:
        """One line: name, map and settings, success rates."""
        settings = self.title.split("—", 1)[1].strip() if "—" in self.title else ""
        what = self.scenario + (f"; {settings}" if settings else "")
        rates = ", ".join(f"{m} {r}" for m, r in self.rates) or "no evaluation in its card"
        return f"{self.name}: {what}. success: {rates}"


def read_card(name: str) -> ModelInfo:
    path = find(name)
    if path is None:
        raise ValueError(unknown_model_message(name))
    card = path.parent / "MODEL_CARD.md"
    text = card.read_text(encoding="utf-8") if card.is_file() else ""
    title = next((ln[2:].strip() for ln in text.splitlines() if ln.startswith("# ")), name)
    m = re.search(r"^- scenario: (.+)$", text, flags=re.M)
    scenario = m.group(1).replace("`", "").strip() if m else "map not stated"
    rates = []
    # the evaluation table only (a card may hold other tables, e.g. a study arm's figures over seeds)
    evaluation = re.split(r"^## Evaluation.*$", text, maxsplit=1, flags=re.M)
    table = re.split(r"^## ", evaluation[1], maxsplit=1, flags=re.M)[0] if len(evaluation) > 1 else text
    for ln in table.splitlines():
        cells = [c.strip() for c in ln.strip().strip("|").split("|")]
        if len(cells) >= 3 and cells[0] not in ("map", "") and not set(cells[0]) <= set("-") and "%" in cells[2]:
            rates.append((cells[0], cells[2].replace(" %", "%")))
    return ModelInfo(name, path, title, scenario, rates)


def list_models() -> list[ModelInfo]:
    return [read_card(n) for n in model_names()]


def format_listing(infos: list[ModelInfo]) -> str:
    lines = []
    for info in infos:
        tags = [t for t, n in (("recommended for maps you draw", RECOMMENDED), ("the paper's setting", PAPERS))
                if info.name == n]
        lines.append(info.line() + (f"  [{'; '.join(tags)}]" if tags else ""))
    names = {i.name for i in infos}
    if RECOMMENDED in names:
        lines.append("")
        lines.append(f"Recommended for maps you draw: {RECOMMENDED} (k_T = 30, the lidar sees the arena walls; "
                     "test it with lidar.detect_walls true). The paper's setting: "
                     f"{PAPERS if PAPERS in names else 'not shipped'}.")
    lines.append("Use a name wherever a CHECKPOINT is asked for, e.g. 'uavsim evaluate "
                 f"{RECOMMENDED if RECOMMENDED in names else (infos[0].name if infos else 'NAME')}'.")
    return "\n".join(lines)


def register(groups) -> None:
    p = groups.add_parser("models", help="list the shipped agents (usable by name as CHECKPOINT)",
                          description="List the trained agents found (UAVSIM_MODEL_PATH, then models/), "
                                      "one line from each model card: training map and settings, test "
                                      "success rates. A name works wherever a CHECKPOINT is asked for.")
    p.set_defaults(func=cmd_models)


def cmd_models(args) -> int:
    import sys

    infos = list_models()
    if not infos:
        print("uavsim models: no models found (looked in: " + ", ".join(map(str, model_dirs())) + ")",
              file=sys.stderr)
        return 1
    print(format_listing(infos))
    return 0
