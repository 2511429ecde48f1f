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

One module per concern: ``loading`` (``load_scenario``, map families), ``reading`` (sources ->
plain JSON), ``messages`` (the schema and its errors in words), ``overrides`` (``make(...,
key=value)``), ``build`` (JSON <-> dataclasses), ``checks``, ``feasibility`` and ``sampling``
(what the schema cannot check; trial resets), ``generator`` (obstacle draws) and ``spawn``
(start positions): the last two are the env's samplers at every reset, and the trial resets use
them. ``mapcheck`` is a map's whole check as ``uavsim scenario check`` and the editor report it.
"""
from __future__ import annotations

from uavsim.geometry import obstacles_array  # re-exported: callers import it from here too

from .build import SECTIONS, scenario_hash, scenario_to_dict
from .checks import PER_EPISODE_TEST_DRAWS
from .errors import ScenarioError
from .feasibility import FEASIBILITY_GRID, free_space_extremes, free_space_grid
from .generator import MAX_CANDIDATES_PER_OBSTACLE, draw_obstacles, episode_obstacles, varies_per_episode
from .loading import load_scenario
from .messages import SCHEMA_PATH, scenario_schema
from .overrides import EXTRA_OVERRIDES
from .reading import SCENARIO_DIR, bundled_scenarios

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

