"""The scenario data model: every parameter of the model (``docs/MODEL.md``) as a frozen dataclass field.

This module is the contract between scenario loading (``uavsim.scenario``), the simulation
(``uavsim.world``, ``lidar``, ``dynamics``, ``reward``, ``env``) and rendering. It holds data
only: no Pymunk, no I/O, no validation (``uavsim.scenario`` validates before it builds these).

Units: world units (the arena is ``width x height``), one env step = one time unit, angles in
radians unless a name ends in ``_deg``. Defaults are the paper's (Table 1); decisions the paper
leaves open are marked (D) as in docs/MODEL.md. The schema bounds every number and the loader
checks the limits that depend on other fields (``uavsim scenario check`` says which).

JSON layout (see ``uavsim/schemas/scenario.schema.json``): one object per section, keys equal
to the field names below, e.g. ``{"reward": {"k_T": 10}}``. ``gymnasium.make`` overrides use the
flat names in ``OVERRIDES`` (e.g. ``capture_radius=3, noise=True``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field


@dataclass(frozen=True)
class ArenaParams:
    """The rectangle the UAVs fly in; x right, y up, origin at the lower-left corner."""

    width: float = 300.0
    """w, world units (Table 1)."""
    height: float = 300.0
    """h, world units (Table 1)."""


@dataclass(frozen=True)
class Obstacle:
    """A static circular obstacle."""

    x: float
    y: float
    radius: float


@dataclass(frozen=True)
class ObstacleGenerator:
    """Random obstacles: ``count`` circles with radius ~ U[radius_min, radius_max].

    With ``count_max`` set, each draw first picks its number of circles uniformly from
    ``count, ..., count_max`` (a map family across densities when ``per_episode`` is true).

    Centres are uniform inside the arena so that each circle lies fully inside it. When
    ``per_episode`` is false the layout is drawn once from ``seed`` and fixed for the scenario;
    when true it is redrawn at every reset from the env's ``np_random`` (``seed`` unused).
    """

    count: int
    radius_min: float
    radius_max: float
    seed: int = 0
    per_episode: bool = False
    allow_overlap: bool = True
    """If false, circles are placed without overlapping one another (rejection sampling)."""
    count_max: int | None = None
    """If set (>= count), each draw's number of circles is ~ U{count, ..., count_max}."""


@dataclass(frozen=True)
class ObstacleLayout:
    """One map of a family (``obstacle_layouts``): its name and its fixed circles."""

    name: str
    obstacles: tuple[Obstacle, ...] = ()


@dataclass(frozen=True)
class PursuerSpawn:
    """A fixed pursuer start; ``heading`` None means theta0 ~ U[0, 2pi)."""

    x: float
    y: float
    heading: float | None = None


@dataclass(frozen=True)
class EvaderSpawn:
    """A fixed evader start; velocity components None are drawn per Eq. 8's ranges."""

    x: float
    y: float
    vx: float | None = None
    vy: float | None = None


@dataclass(frozen=True)
class PursuerParams:
    """Pursuer dynamics (Eq. 7)."""

    v_max: float = 2.0
    """v_p^max, world units per step."""
    dv_max: float = 0.5
    """Delta v_max, speed change per step at |lambda_v| = 1."""
    dtheta_max: float = math.pi / 6
    """Delta theta_max, heading change per step at |lambda_theta| = 1, radians."""
    radius: float = 1.0
    """Collision radius, world units (D)."""
    v0: float = 0.0
    """Initial speed (D)."""
    spawn: PursuerSpawn | None = None
    """Fixed start, or None to spawn uniformly in free space."""


@dataclass(frozen=True)
class EvaderParams:
    """Evader motion (Eq. 8, 9)."""

    vx_max: float = 1.0
    """v_ex^max, world units per step."""
    vy_max: float = 1.0
    """v_ey^max, world units per step."""
    sense_range: float = 15.0
    """Distance from the evader to an obstacle surface at which it turns away (D)."""
    radius: float = 1.0
    """Collision radius (D): the evader never overlaps an obstacle by more than this."""
    max_redraws: int = 20
    """Eq. 9 redraws allowed per step before the evader stays in place for that step (D)."""
    spawn: EvaderSpawn | None = None
    """Fixed start, or None to spawn uniformly in free space."""


@dataclass(frozen=True)
class LidarParams:
    """The pursuer's 9-ray range sensor."""

    n_rays: int = 9
    """Number of rays; the observation has 11 + n_rays entries (20 for the paper's 9)."""
    range: float = 15.0
    """r_cap, world units (Table 1)."""
    fov_deg: float = 360.0
    """Field of view. 360: rays evenly around, ray i at theta + (i - 5) 2pi/9 (D);
    less than 360: rays span [-fov/2, +fov/2] evenly. The middle ray points along the heading."""
    detect_walls: bool = False
    """Whether rays see the arena boundary (D: no)."""
    noise: bool = False
    """Add N(0, noise_sigma) to the normalised rays o9..o17, clipped to [0, 1] (Sec. 5.2)."""
    noise_sigma: float = 0.05
    """The paper's N(0, 1) scaled by 1/20."""


@dataclass(frozen=True)
class RewardParams:
    """The six reward terms (Eq. 10-17)."""

    k_T: float = 10.0
    """Terminal reward magnitude: +k_T on capture, -k_T on collision or leaving the arena."""
    k_D: float = 0.05
    """Distance term gain: k_D (d_last - d_now)."""
    k_theta: float = 0.2
    """Angle term gain: (k_theta / pi)(pi/2 - |alpha|)."""
    k_obs: float = 1.5
    """Obstacle term gain: max(-k_obs sum_i (1/d_i - 1/r_cap), -r_clip)."""
    r_clip: float = 0.5
    """Lower bound magnitude of the obstacle term."""
    k_line: float = 0.2
    """Line term gain: k_line (d_v - d_thr) / d_thr (D: its own parameter, default k_theta)."""
    d_thr: float = 10.0
    """Line term threshold distance on the forward ray."""
    k_V: float = 0.2
    """Speed term gain: -k_V (v_c - v_p) when v_p < v_c."""
    v_c: float = 0.5
    """Speed below which the speed term penalises."""


@dataclass(frozen=True)
class EpisodeParams:
    """Episode rules: outcomes and spawns."""

    capture_radius: float = 5.0
    """Capture when the pursuer-evader distance d_t <= this (D)."""
    max_steps: int = 500
    """T: step at which the episode is truncated with outcome 'timeout'."""
    spawn_clearance: float = 5.0
    """Minimum distance of a random spawn from every obstacle surface and wall (D)."""
    min_spawn_separation: float = 30.0
    """Minimum pursuer-evader distance at a random spawn (D)."""


@dataclass(frozen=True)
class GuideParams:
    """Beyond the paper (``uavsim.guide``): the observation's target entries describe a waypoint
    on a path planned on the lidar hits of this episode, instead of the evader."""

    cell: float = 2.0
    """Side of the memory grid's cells, world units."""
    inflate: float = 2.5
    """Every cell within this distance of a lidar hit is blocked, world units."""
    replan_every: int = 5
    """Steps between plans (a plan is also redone when the memory gains a blocked cell)."""
    lookahead: int = 20
    """The waypoint is at most this many path nodes ahead."""
    shaping: str = "evader"
    """"evader": the paper's distance and angle terms; "path": both on the guide (path length,
    angle to the waypoint)."""


GUIDE_SHAPINGS = ("evader", "path")


@dataclass(frozen=True)
class Scenario:
    """A complete, validated scenario. Build with ``uavsim.scenario.load_scenario``."""

    name: str = "unnamed"
    description: str = ""
    arena: ArenaParams = field(default_factory=ArenaParams)
    obstacles: tuple[Obstacle, ...] = ()
    """Fixed obstacles (for a non-per-episode generator: the drawn layout)."""
    generator: ObstacleGenerator | None = None
    """Set when obstacles come from a generator (``obstacles`` then holds the fixed draw,
    or is empty when ``generator.per_episode``)."""
    layouts: tuple[ObstacleLayout, ...] = ()
    """A family of fixed layouts (``obstacle_layouts``), one drawn per episode; ``obstacles`` is then empty."""
    pursuer: PursuerParams = field(default_factory=PursuerParams)
    evader: EvaderParams = field(default_factory=EvaderParams)
    lidar: LidarParams = field(default_factory=LidarParams)
    reward: RewardParams = field(default_factory=RewardParams)
    episode: EpisodeParams = field(default_factory=EpisodeParams)
    guide: GuideParams | None = None
    """Beyond the paper: the memory guide (``uavsim.guide``); None (the default) is the paper's observation."""
    source: str | None = None
    """The file this scenario was loaded from, if any (for error messages)."""


# Flat names accepted as gymnasium.make(...) / load_scenario(...) overrides -> (section, field).
OVERRIDES: dict[str, tuple[str, str]] = {
    "width": ("arena", "width"),
    "height": ("arena", "height"),
    "v_p_max": ("pursuer", "v_max"),
    "dv_max": ("pursuer", "dv_max"),
    "dtheta_max": ("pursuer", "dtheta_max"),
    "pursuer_radius": ("pursuer", "radius"),
    "v0": ("pursuer", "v0"),
    "v_ex_max": ("evader", "vx_max"),
    "v_ey_max": ("evader", "vy_max"),
    "evader_sense_range": ("evader", "sense_range"),
    "evader_radius": ("evader", "radius"),
    "evader_max_redraws": ("evader", "max_redraws"),
    "n_rays": ("lidar", "n_rays"),
    "lidar_range": ("lidar", "range"),
    "fov_deg": ("lidar", "fov_deg"),
    "detect_walls": ("lidar", "detect_walls"),
    "noise": ("lidar", "noise"),
    "noise_sigma": ("lidar", "noise_sigma"),
    "k_T": ("reward", "k_T"),
    "k_D": ("reward", "k_D"),
    "k_theta": ("reward", "k_theta"),
    "k_obs": ("reward", "k_obs"),
    "r_clip": ("reward", "r_clip"),
    "k_line": ("reward", "k_line"),
    "d_thr": ("reward", "d_thr"),
    "k_V": ("reward", "k_V"),
    "v_c": ("reward", "v_c"),
    "capture_radius": ("episode", "capture_radius"),
    "max_steps": ("episode", "max_steps"),
    "spawn_clearance": ("episode", "spawn_clearance"),
    "min_spawn_separation": ("episode", "min_spawn_separation"),
}
"""Also accepted by make()/load_scenario(): ``obstacles`` (list of (x, y, r) or dicts),
``generator`` (dict as in the JSON ``obstacle_generator``), ``guide`` (dict as in the JSON
``guide`` section, or None for the paper's observation), ``pursuer_spawn`` and
``evader_spawn`` (dicts as in the JSON, or None to randomise)."""

OUTCOMES = ("captured", "collision", "out_of_bounds", "timeout")
REWARD_TERMS = ("terminal", "distance", "angle", "obstacle", "line", "speed")
