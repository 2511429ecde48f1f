"""Scenario loading and validation: JSON file / dict / overrides -> a frozen ``params.Scenario``.

A scenario file has one object per section of ``uavsim.params`` (``arena``, ``pursuer``,
``evader``, ``lidar``, ``reward``, ``episode``) with keys equal to the dataclass field names,
plus ``name``, ``description``, an optional ``$schema`` and either ``obstacles`` (a list of
``{"x", "y", "radius"}``) or ``obstacle_generator``. Every field is optional; omitted fields
take the paper's defaults. The format is ``uavsim/schemas/scenario.schema.json``.

Loading checks everything and fails with one ``ScenarioError`` whose message is
``"<source>: <json.path>: <problem>"``, e.g. ``simple.json: obstacles[3].radius: must be > 0,
got -1``. The schema covers keys, types and ranges (every number is bounded); code covers what a
schema cannot: NaN and infinity, nesting depth and integer size, speeds and radii against the
arena, reward terms that could overflow, obstacles outside the arena, fixed spawns inside / near
obstacles, impossible spawn separation, maps where no valid spawn exists (a free-space grid
search), and spawns the env's sampler cannot find (trial draws).

One module per concern: ``reading`` (sources -> plain JSON), ``messages`` (the schema and its
errors in words), ``overrides`` (``make(..., key=value)``), ``build`` (JSON <-> dataclasses),
``checks``, ``feasibility`` and ``sampling`` (what the schema cannot check; trial resets),
``generator`` (obstacle draws) and ``spawn`` (start positions): the last two are the env's
samplers at every reset, and the trial resets use them.
"""
from __future__ import annotations

from typing import Any

from uavsim import params as P
from uavsim.geometry import obstacles_array  # re-exported: callers import it from here too

from .build import SECTIONS, build, scenario_hash, scenario_to_dict
from .checks import PER_EPISODE_TEST_DRAWS
from .errors import ScenarioError
from .feasibility import FEASIBILITY_GRID, free_space_extremes, free_space_grid
from .generator import MAX_CANDIDATES_PER_OBSTACLE, draw_obstacles, episode_obstacles, varies_per_episode
from .messages import SCHEMA_PATH, check_document, scenario_schema
from .overrides import EXTRA_OVERRIDES, apply_overrides, call_label
from .reading import SCENARIO_DIR, bundled_scenarios, read_source

__all__ = [
    "EXTRA_OVERRIDES",
    "FEASIBILITY_GRID",
    "MAX_CANDIDATES_PER_OBSTACLE",
    "PER_EPISODE_TEST_DRAWS",
    "SCENARIO_DIR",
    "SCHEMA_PATH",
    "SECTIONS",
    "ScenarioError",
    "bundled_scenarios",
    "draw_obstacles",
    "episode_obstacles",
    "free_space_extremes",
    "free_space_grid",
    "load_scenario",
    "obstacles_array",
    "scenario_hash",
    "scenario_schema",
    "scenario_to_dict",
    "varies_per_episode",
]


def load_scenario(source: Any = "simple", **overrides: Any) -> P.Scenario:
    """Load, validate and build a scenario.

    ``source`` is a bundled name (``"simple"``, ``"complex"``, ``"generated-1000"``), a path to
    a JSON file, a dict in the JSON layout, or a ``Scenario`` (re-validated, then overridden);
    a list of those is a map family (``uavsim.scenario.family``: one layout drawn per episode).
    ``overrides`` are the flat names of ``uavsim.params.OVERRIDES`` (``capture_radius=3``,
    ``noise=True``...) plus ``obstacles`` (list of ``(x, y, r)``, dicts or an (N, 3) array),
    ``generator`` (dict as the JSON ``obstacle_generator``, or None), ``pursuer_spawn`` and
    ``evader_spawn`` (dicts as in the JSON, or None to randomise). ``obstacles`` replaces a
    generator and ``generator`` replaces fixed obstacles.

    Raises ``ScenarioError`` (a ``ValueError``) naming the source, the JSON path (or the
    keyword) and the problem.
    """
    if isinstance(source, (list, tuple)):  # several maps: a family, one layout per episode
        from .family import family_document

        source = family_document(source) if len(source) != 1 else source[0]
    data, label, origin = read_source(source)
    check_document(data, label)
    if overrides:
        data = apply_overrides(data, overrides)
        label = f"{label} with {call_label(overrides)}"
    return build(data, label, origin)
