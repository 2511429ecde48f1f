"""The reproduction's experiments: each training run, its map, its settings and its test maps
(``tools/reproduce.py``; docs/RESULTS.md's rows)."""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Experiment:
    """One training run of the reproduction, and the maps its agent is tested on."""

    algo: str
    noise: bool = False
    """Lidar noise during training."""
    scenario: str = "simple"
    """Training map: a bundled name or a path (relative to the checkout)."""
    test_maps: tuple[tuple[str, str], ...] = (("simple", "simple"), ("complex", "complex"))
    """(label, scenario) pairs: the labels are the table's 'test map' column and the eval file names."""
    ablation: str | None = None
    """None for the paper's experiments; else what the run changes (a 'Beyond the paper' row)."""
    agent: tuple[str, ...] = ("grad_clip_mode=norm",)
    """``--set`` items of the run. The shipped runs were trained when total-norm clipping was
    MPTD3's default (value clipping is now); pinned so a reproduction trains what they trained."""
    model: str | None = None
    """Its folder under models/ (default NAME-simple: the training map)."""


WALL_MAPS = (("simple", "scenarios/simple-walls.json"), ("complex", "scenarios/complex-walls.json"))
EXPERIMENTS: dict[str, Experiment] = {
    "td3": Experiment("td3"),
    "mptd3": Experiment("mptd3", model="mptd3-norm-simple"),  # models/mptd3-simple is the value-clipping agent
    "mptd3-noise": Experiment("mptd3", noise=True),
    # Ablations testing RESULTS.md's findings, each a change in the scenario file only; the agent
    # config is the paper's. Not part of `all` unless named.
    "mptd3-kT30": Experiment("mptd3", scenario="scenarios/simple-kT30.json",
                             ablation="k_T = 30 (capture outweighs following)"),
    "mptd3-kT30-walls": Experiment("mptd3", scenario="scenarios/simple-kT30-walls.json", test_maps=WALL_MAPS,
                                   ablation="k_T = 30, and the lidar sees the arena walls (tested so too)"),
    # the walls ablation trained on a map family instead of the simple map (success against density)
    "mptd3-family-kT30-walls": Experiment("mptd3", scenario="scenarios/family-kT30-walls.json", test_maps=WALL_MAPS,
                                          ablation="as k_T = 30 + walls, trained on a map family (0-30 circles, "
                                                   "a new layout every episode)", model="mptd3-family-kT30-walls"),
}
PAPER_EXPERIMENTS = [n for n, e in EXPERIMENTS.items() if e.ablation is None]
GIF_EPISODES = 3
"""Consecutive episodes per GIF, as they come (no picking of seeds or outcomes)."""
