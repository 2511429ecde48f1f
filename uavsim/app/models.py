"""The shipped agents by name: ``uavsim evaluate mptd3-simple``, ``uavsim models``.

A model is a folder ``NAME/`` holding ``actor.pt`` (or a run's ``checkpoint.pt``) and a
``MODEL_CARD.md``. Folders are searched in the directories of the ``UAVSIM_MODEL_PATH``
environment variable (``os.pathsep``-separated), then in the checkout's ``models/``.

A command's CHECKPOINT argument is resolved by ``resolve``: an existing file is used as given;
otherwise a bare name (no directory part, no ``.pt``) is looked up as a model; an unknown name
fails with "did you mean" and the list. The agents package never imports uavsim, so names are
resolved here, in the app layer; ``load_policy`` below is ``agents.load_policy`` with names.
"""
from __future__ import annotations

import difflib
import os
import re
from dataclasses import dataclass
from pathlib import Path

MODEL_PATH_VAR = "UAVSIM_MODEL_PATH"
CHECKOUT_MODELS = Path(__file__).resolve().parents[2] / "models"
POLICY_FILES = ("actor.pt", "checkpoint.pt")

RECOMMENDED = "mptd3-kT30-walls-simple"
"""The agent that flies best on maps a user draws: k_T = 30 and a lidar that sees the arena
walls (over 99.5 % on simple-walls and complex-walls, 1000 test episodes each; its model card)."""
PAPERS = "mptd3-simple"
"""The paper's setting (MPTD3, k_T = 10, walls invisible to the lidar)."""


def model_dirs() -> list[Path]:
    """Where models are looked for, in order."""
    extra = [Path(p) for p in os.environ.get(MODEL_PATH_VAR, "").split(os.pathsep) if p]
    return [*extra, CHECKOUT_MODELS]


def _policy_file(folder: Path) -> Path | None:
    for name in POLICY_FILES:
        if (folder / name).is_file():
            return folder / name
    return None


def model_names() -> list[str]:
    """Every model found, first place first (a name found twice: the first one counts)."""
    names: list[str] = []
    for d in model_dirs():
        if d.is_dir():
            for sub in sorted(d.iterdir()):
                if sub.is_dir() and _policy_file(sub) is not None and sub.name not in names:
                    names.append(sub.name)
    return names


def find(name: str) -> Path | None:
    """The policy file of the model ``name``; None when there is none."""
    for d in model_dirs():
        path = _policy_file(d / name)
        if path is not None:
            return path
    return None


def looks_like_name(text: str) -> bool:
    """A bare model name: no directory part and not a ``.pt`` file."""
    return bool(text) and os.sep not in text and "/" not in text and not text.endswith(".pt")


def unknown_model_message(name: str) -> str:
    names = model_names()
    close = difflib.get_close_matches(name, names, n=1, cutoff=0.5)
    hint = f"; did you mean {close[0]!r}?" if close else ""
    listing = ", ".join(names) if names else "none found"
    return f"{name}: no such file, and no shipped model of that name{hint} (models: {listing}; see 'uavsim models')"


def resolve(policy: str | os.PathLike) -> str | os.PathLike:
    """``policy`` as given when it exists or looks like a path; the model's file for a model
    name; ``ValueError`` ("did you mean") for a name that is neither."""
    text = os.fspath(policy)
    if os.path.lexists(text) or not looks_like_name(text):
        return policy
    path = find(text)
    if path is None:
        raise ValueError(unknown_model_message(text))
    return path


def load_policy(policy: str | os.PathLike):
    """``agents.load_policy`` that also takes a model name (``load_policy("mptd3-simple")``)."""
    import agents

    return agents.load_policy(resolve(policy))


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
    for ln in text.splitlines():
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
