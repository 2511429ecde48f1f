"""The shipped agents by name: ``uavsim evaluate mptd3-simple``, ``uavsim models``.

A model is a folder ``NAME/`` holding ``actor.pt`` (or a run's ``checkpoint.pt``) and a
``MODEL_CARD.md``. The lookup is ``agents.modelpath`` (one implementation, torch-free): the folders
of ``UAVSIM_MODEL_PATH`` (``os.pathsep``-separated), then the shipped models (``SHIPPED_MODELS``),
which this module registers when imported (``agents.add_model_dir``) and which the
``agents.model_dirs`` entry point (``shipped_model_dirs``) declares, so
``agents.load_policy("mptd3-simple")`` works in a fresh interpreter too.

A command's CHECKPOINT argument is resolved by ``resolve``: an existing file is used as given;
otherwise a bare name (no directory part, no ``.pt``) is looked up as a model; an old name listed
in ``models/aliases.json`` leads to its new name with a deprecation message; an unknown name
fails with "did you mean", the list and the folders searched. ``load_policy`` below also reads a
Stable-Baselines3 model zip (``uavsim.app.zoo.sb3``).
"""
from __future__ import annotations

import os
import re
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from agents import modelpath

MODEL_PATH_VAR = modelpath.MODEL_PATH_VAR
SHIPPED_MODELS = Path(resources.files("uavsim.models"))
"""The shipped agents' folder, the package ``uavsim.models``: the checkout's ``models/`` in a source
or editable install, ``uavsim/models/`` in an installed wheel (pyproject.toml maps the one to the other)."""
POLICY_FILES = modelpath.POLICY_FILES

RECOMMENDED = "mptd3-kT30-walls-guided-dense-softerobs"
"""The agent recommended for maps a user draws: ``mptd3-kT30-walls-simple`` (k_T = 30, a lidar that
sees the arena walls) fine-tuned for 1000 episodes on a family of dense drawn maps with the memory
guide on (``uavsim.guide``: the evader entries describe a waypoint planned on its own lidar hits)
and a soft obstacle term (k_obs = 0.2, r_clip = 0.1; the paper's 1.5 and 0.5), which it trained with
and is flown with. On the held-out density suite it catches 8.5 points more than the plain walls
agent, paired over 45 layouts (+6.0 to +11.2); its arm beat the arm of
``mptd3-kT30-walls-guided-dense-softobs`` (k_obs = 0.5, r_clip = 0.2) by 1.9 points on the validation
suite (+1.2 to +2.7) and 1.0 on the held-out one (+0.1 to +2.0), three seeds each; 99.8 % / 100.0 % on
simple-walls / complex-walls (its card). Every command flies it with its training settings (``envs.trained_settings``)."""
PAPERS = "mptd3-simple"
"""The paper's setting: MPTD3 on the simple map, k_T = 10, walls invisible to the lidar, the
critic's gradient clipped element-wise by value (Sec. 4.3's wording, the default config): seed 0
of the study's value-clipping arm (its card gives the arm over its seeds). The same with clipping
by total norm is ``mptd3-norm-simple``."""
NAMES_NOTE = ("The name mptd3-simple is the value-clipping agent (the default config; its old name "
              "mptd3-value-simple still works); the agent clipping by total norm is mptd3-norm-simple")
"""What ``uavsim models`` says about the two MPTD3 names a user may have typed before."""


def shipped_model_dirs() -> list[Path]:
    """The folders of the agents shipped with uavsim (the ``agents.model_dirs`` entry point)."""
    return [SHIPPED_MODELS]


modelpath.add_model_dir(SHIPPED_MODELS)

model_dirs = modelpath.model_dirs
model_names = modelpath.model_names
find = modelpath.find_model
looks_like_name = modelpath.looks_like_name


def unknown_model_message(name: str) -> str:
    return modelpath.unknown_model_message(name, see="; see 'uavsim models'")


def resolve(policy: str | os.PathLike) -> str | os.PathLike:
    """``policy`` as given when it exists or looks like a path; the model's file for a model
    name (an old name: its new name's, with a deprecation message on stderr); ``ValueError``
    ("did you mean", the names, the folders searched) for a name that is neither."""
    text = os.fspath(policy)
    if looks_like_name(text) and not os.path.lexists(text):
        renamed = modelpath.alias(text)
        if renamed is not None and not any(modelpath.policy_file(d / text) for d in model_dirs()):
            import sys

            print(f"uavsim: warning: {modelpath.alias_message(text, *renamed)}", file=sys.stderr)
            policy = renamed[0]
    return modelpath.resolve(policy, see="; see 'uavsim models'")


def load_policy(policy: str | os.PathLike):
    """``agents.load_policy`` that also takes a model name (``load_policy("mptd3-simple")``) and a
    Stable-Baselines3 model zip (``uavsim.app.zoo.sb3.SB3Policy``)."""
    from uavsim.app.zoo import sb3

    path = resolve(policy)
    if sb3.is_sb3_zip(path):
        return sb3.load(path)
    import agents

    return agents.load_policy(path)


def check_spaces(path: str | os.PathLike, policy, env) -> None:
    """A Stable-Baselines3 model's observation and action spaces against ``env``'s (``ValueError``
    naming ``path``); nothing to check for this package's own policies (``runs.check_policy_fits``)."""
    from uavsim.app.zoo import sb3

    if isinstance(policy, sb3.SB3Policy):
        sb3.check_spaces(path, policy, env)


# ---------------------------------------------------------------------------- model cards
@dataclass(frozen=True)
class ModelInfo:
    name: str
    path: Path
    title: str
    """The card's heading."""
    scenario: str
    """The training map (file) and its lidar noise, as the card says."""
    rates: list[tuple[str, str, str]]
    """(test map, capture rate, tracking rate) from the card's evaluation table ("?" where it has none)."""

    def line(self) -> str:
        """One line: name, map and settings, both rates per test map."""
        settings = self.title.split("—", 1)[1].strip() if "—" in self.title else ""
        what = self.scenario + (f"; {settings}" if settings else "")
        rates = "; ".join(f"{m} {c} / {t}" for m, c, t in self.rates) or "no evaluation in its card"
        return f"{self.name}: {what}. capture / tracking rate: {rates}"


def _column(header: list[str], *names: str) -> int | None:
    return next((i for i, c in enumerate(header) if c.lower() in names), None)


def read_card(name: str) -> ModelInfo:
    path = find(name)
    if path is None:
        raise ValueError(unknown_model_message(name))
    card = path.parent / "MODEL_CARD.md"
    text = ""
    # a card is data too: a regular file inside the model's folder, at most 1 MiB, else none is shown
    if card.is_file() and modelpath.escape_problem(path.parent, card) is None and card.stat().st_size <= 1 << 20:
        text = card.read_text(encoding="utf-8", errors="replace")
    title = next((ln[2:].strip() for ln in text.splitlines() if ln.startswith("# ")), name)
    m = re.search(r"^- scenario: (.+)$", text, flags=re.M)
    scenario = m.group(1).replace("`", "").strip() if m else "map not stated"
    rates = []
    # the evaluation table only (a card may hold other tables, e.g. a study arm's figures over seeds)
    evaluation = re.split(r"^## Evaluation.*$", text, maxsplit=1, flags=re.M)
    table = re.split(r"^## ", evaluation[1], maxsplit=1, flags=re.M)[0] if len(evaluation) > 1 else text
    capture = tracking = None
    for ln in table.splitlines():
        if not ln.lstrip().startswith("|"):
            continue
        cells = [c.strip() for c in ln.strip().strip("|").split("|")]
        if cells[0] == "map":  # the header: which column holds which rate
            capture = _column(cells, "capture rate", "capture", "success")
            tracking = _column(cells, "tracking rate", "tracking")
            continue
        if capture is None or not cells[0] or set(cells[0]) <= set("-") or len(cells) <= capture:
            continue
        if "%" in cells[capture]:
            shown = cells[tracking] if tracking is not None and len(cells) > tracking else "?"
            rates.append((cells[0], cells[capture].replace(" %", "%"), shown.replace(" %", "%")))
    return ModelInfo(name, path, title, scenario, rates)


def list_models() -> list[ModelInfo]:
    return [read_card(n) for n in model_names()]


def format_listing(infos: list[ModelInfo]) -> str:
    lines = []
    for info in infos:
        tags = [t for t, n in (("recommended for drawn maps", RECOMMENDED), ("the paper's setting", PAPERS))
                if info.name == n]
        lines.append(info.line() + (f"  [{'; '.join(tags)}]" if tags else ""))
    names = {i.name for i in infos}
    lines.append("")
    lines.append("capture rate: test episodes that end captured; tracking rate: 1 - collision - out of bounds "
                 "(captured or still tracking at the time limit, the paper's reading of success).")
    if RECOMMENDED in names:
        lines.append(f"Recommended for drawn maps: {RECOMMENDED} (k_T = 30, the lidar sees the arena walls, and a "
                     "waypoint planned on its own lidar hits in place of the evader, fine-tuned so on dense maps with "
                     "a soft obstacle term; every command flies it so).")
    if PAPERS in names:
        lines.append(f"The paper's setting: {PAPERS} (k_T = 10, walls invisible to the lidar, gradient clipping "
                     f"by value). {NAMES_NOTE}.")
    lines.append("Use a name wherever a CHECKPOINT is asked for, e.g. 'uavsim evaluate "
                 f"{RECOMMENDED if RECOMMENDED in names else (infos[0].name if infos else 'NAME')}'.")
    return "\n".join(lines)
