"""The observation vector (Eq. 1-6): names, positions, bounds, and how it is built.

``ObservationLayout`` is the one description of the ``11 + n_rays`` float32 entries; the env
builds its observation space and its observations with it, and scripted policies and displays
read entries through it instead of hard-coded indices::

    layout = ObservationLayout.for_scenario(env.unwrapped.scenario)
    alpha = float(obs[layout.alpha]) * math.pi       # signed angle heading -> evader
    rays = obs[layout.rays]                          # d_i / r_cap, ray 1 first
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from gymnasium import spaces

from .geometry import TWO_PI, Sight
from .params import Scenario


@dataclass(frozen=True, eq=False)
class ObservationLayout:
    """Names, index of each entry (or slice of a group) and bounds of the observation.

    | index | name | value | range |
    |---|---|---|---|
    | 0, 1 | pursuer_x, pursuer_y | x / w, y / h | [0, 1] |
    | 2 | pursuer_heading | (theta_p mod 2 pi) / pi - 1 | [-1, 1] |
    | 3 | pursuer_speed | v_p / v_p_max | [0, 1] |
    | 4, 5 | evader_x, evader_y | x / w, y / h | [0, 1] |
    | 6 | evader_heading | (atan2(vy, vx) mod 2 pi) / pi - 1 | [-1, 1] |
    | 7 | evader_speed | v_e / v_p_max | [0, v_e_max / v_p_max] |
    | 8 .. 7 + n | ray_1 .. ray_n | d_i / r_cap | [0, 1] |
    | 8 + n | bearing | beta / pi | [-1, 1] |
    | 9 + n | distance | d_t / sqrt(w^2 + h^2) | [0, 1] |
    | 10 + n | alpha | alpha / pi | [-1, 1] |
    """

    n_rays: int
    width: float
    height: float
    v_p_max: float
    """The pursuer's top speed: both speeds are divided by it (as in the paper)."""
    v_e_max: float
    """The evader's top speed, hypot(v_ex_max, v_ey_max)."""
    lidar_range: float
    noise_sigma: float | None = None
    """Standard deviation of the Gaussian noise on the observed rays; None: no noise."""

    names: tuple[str, ...] = field(init=False)
    diagonal: float = field(init=False)
    """sqrt(w^2 + h^2): the distance entry's scale."""
    low: np.ndarray = field(init=False, repr=False)
    high: np.ndarray = field(init=False, repr=False)

    # indices (int) of single entries and slices of groups
    pursuer_xy = slice(0, 2)
    pursuer_heading = 2
    pursuer_speed = 3
    evader_xy = slice(4, 6)
    evader_heading = 6
    evader_speed = 7

    def __post_init__(self) -> None:
        n = self.n_rays
        names = ("pursuer_x", "pursuer_y", "pursuer_heading", "pursuer_speed", "evader_x", "evader_y",
                 "evader_heading", "evader_speed", *(f"ray_{i}" for i in range(1, n + 1)),
                 "bearing", "distance", "alpha")
        low = np.array([0, 0, -1, 0, 0, 0, -1, 0] + [0] * n + [-1, 0, -1], dtype=np.float32)
        high = np.array([1, 1, 1, 1, 1, 1, 1, self.v_e_max / self.v_p_max] + [1] * n + [1, 1, 1],
                        dtype=np.float32)
        low.flags.writeable = high.flags.writeable = False
        object.__setattr__(self, "names", names)
        object.__setattr__(self, "diagonal", math.hypot(self.width, self.height))
        object.__setattr__(self, "low", low)
        object.__setattr__(self, "high", high)

    @classmethod
    def for_scenario(cls, scenario: Scenario) -> ObservationLayout:
        lp, ep = scenario.lidar, scenario.evader
        return cls(n_rays=lp.n_rays, width=float(scenario.arena.width), height=float(scenario.arena.height),
                   v_p_max=float(scenario.pursuer.v_max), v_e_max=math.hypot(ep.vx_max, ep.vy_max),
                   lidar_range=float(lp.range), noise_sigma=float(lp.noise_sigma) if lp.noise else None)

    # ------------------------------------------------------------------ where things are
    @property
    def size(self) -> int:
        return 11 + self.n_rays

    @property
    def rays(self) -> slice:
        return slice(8, 8 + self.n_rays)

    @property
    def bearing(self) -> int:
        return 8 + self.n_rays

    @property
    def distance(self) -> int:
        return 9 + self.n_rays

    @property
    def alpha(self) -> int:
        return 10 + self.n_rays

    def index(self, name: str) -> int:
        """Position of the entry ``name`` (one of ``names``)."""
        try:
            return self.names.index(name)
        except ValueError:
            raise KeyError(f"no observation entry {name!r}; entries: {', '.join(self.names)}") from None

    def as_dict(self, obs: np.ndarray) -> dict[str, float]:
        """The entries of one observation by name (normalised values, as observed)."""
        return dict(zip(self.names, np.asarray(obs, dtype=float).tolist()))

    def space(self) -> spaces.Box:
        return spaces.Box(self.low.copy(), self.high.copy(), dtype=np.float32)

    # ------------------------------------------------------------------ building one
    def observed_rays(self, ranges: list[float], noise_rng: np.random.Generator | None) -> list[float]:
        """Ray entries d_i / r_cap from the true distances; with noise, ``N(0, noise_sigma)``
        added and clipped to [0, 1] (the observation only: rewards use the true distances)."""
        inv_r = 1.0 / self.lidar_range
        if self.noise_sigma is None:
            return [d * inv_r for d in ranges]
        noise = noise_rng.normal(0.0, self.noise_sigma, len(ranges)).tolist()
        return [min(1.0, max(0.0, d * inv_r + z)) for d, z in zip(ranges, noise)]

    def build(self, pursuer, evader, sight: Sight, ranges: list[float],
              noise_rng: np.random.Generator | None = None) -> np.ndarray:
        """The observation of ``pursuer`` (x, y, v, theta) and ``evader`` (x, y, vx, vy),
        ``sight`` between them and the true ray distances ``ranges`` (``observed_rays``; the
        noise, if any, drawn from ``noise_rng``)."""
        if self.noise_sigma is None:
            inv_r = 1.0 / self.lidar_range
            rays = [d * inv_r for d in ranges]
        else:
            rays = self.observed_rays(ranges, noise_rng)
        w, h, v_max = self.width, self.height, self.v_p_max
        e_speed = math.hypot(evader.vx, evader.vy)
        obs = np.array([
            pursuer.x / w, pursuer.y / h, (pursuer.theta % TWO_PI) / math.pi - 1.0, pursuer.v / v_max,
            evader.x / w, evader.y / h, (math.atan2(evader.vy, evader.vx) % TWO_PI) / math.pi - 1.0,
            e_speed / v_max,
            *rays,
            sight.beta / math.pi, sight.distance / self.diagonal, sight.alpha / math.pi,
        ], dtype=np.float32)
        # Out of the box only for a pursuer outside the arena (the terminal out-of-bounds
        # step) or a fixed evader start velocity beyond (v_ex_max, v_ey_max): clip into it.
        if not (0.0 <= pursuer.x <= w and 0.0 <= pursuer.y <= h) or e_speed > self.v_e_max:
            np.clip(obs, self.low, self.high, out=obs)
        return obs
