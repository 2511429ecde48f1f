"""``PursuitEnv``: the Gymnasium env, a thin shell over world, lidar, dynamics and reward.

``step`` follows a fixed template (highway-env's): simulate -> observe -> reward ->
terminated -> truncated -> info.
"""
from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from . import reward as _reward
from .dynamics import EvaderMotion, EvaderState, PursuerState, pursuer_command
from .lidar import Lidar, forward_index, ray_offsets
from .params import Scenario
from .scenario import draw_obstacles, load_scenario
from .snapshot import Snapshot
from .spawn import sample_spawns
from .world import World, obstacles_array

TWO_PI = 2.0 * math.pi
_NOISE_SEED_BOUND = 2**62
"""Noise generator seeds are drawn from np_random as integers in [0, 2**62) (a bound that fits
int64 keeps the draw on NumPy's fast path)."""


def _wrap_pi(a: float) -> float:
    """Wrap an angle to [-pi, pi)."""
    return (a + math.pi) % TWO_PI - math.pi


class PursuitEnv(gym.Env):
    """A pursuer UAV chases a randomly moving evader among circular obstacles (MPTD3 paper).

    The pursuer steers by changing its heading and speed (Eq. 7); the evader moves in straight
    lines, bounces off the arena edges (Eq. 8) and turns away from obstacles it senses (Eq. 9).
    The pursuer sees obstacles only through a 9-ray lidar. Every equation and default is in
    ``../shared/SPEC.md``; the scenario (arena, obstacles, constants) comes from
    ``uavsim.scenario.load_scenario``.

    ## Action Space

    ``Box(-1, 1, (2,), float32)``: ``[lambda_theta, lambda_v]`` (the paper's order, angle first).
    ``theta' = (theta + lambda_theta * dtheta_max) mod 2 pi``,
    ``v' = clip(v + lambda_v * dv_max, 0, v_p_max)``, then the pursuer moves ``v'`` along
    ``theta'``. Out-of-range actions are clipped into [-1, 1]; an action of the wrong shape or
    containing NaN/inf raises ``ValueError``.

    ## Observation Space

    ``Box(low, high, (11 + n_rays,), float32)``, 20 entries with the default 9 rays (Eq. 1-6):

    | index | observation | range |
    |---|---|---|
    | 0, 1 | pursuer x / w, y / h | [0, 1] |
    | 2 | (theta_p mod 2 pi) / pi - 1 | [-1, 1] |
    | 3 | v_p / v_p_max | [0, 1] |
    | 4, 5 | evader x / w, y / h | [0, 1] |
    | 6 | (theta_e mod 2 pi) / pi - 1, theta_e = atan2(vy, vx) | [-1, 1] |
    | 7 | v_e / v_p_max (the paper divides by the pursuer's max speed) | [0, v_e_max / v_p_max] |
    | 8 .. 16 | lidar ray distances d_i / r_cap (ray 5, index 12, along the heading) | [0, 1] |
    | 17 | beta / pi, beta = bearing of the evader from the pursuer | [-1, 1] |
    | 18 | d_t / sqrt(w^2 + h^2) | [0, 1] |
    | 19 | alpha / pi, alpha = signed angle heading -> line of sight (CCW positive) | [-1, 1] |

    With ``noise=True`` the rays get ``N(0, noise_sigma)`` added and are clipped to [0, 1]
    (observation only). A terminal observation outside the bounds (out of bounds) is clipped.

    ## Rewards

    The sum of six terms (Eq. 10-17), each in ``info["reward_terms"]``: terminal
    (+k_T capture, -k_T collision / out of bounds), distance ``k_D (d_last - d_now)``, angle
    ``(k_theta / pi)(pi/2 - |alpha|)``, obstacle ``max(-k_obs sum(1/d_i - 1/r_cap), -r_clip)``,
    line ``k_line (d_v - d_thr) / d_thr``, speed ``-k_V (v_c - v_p)`` when ``v_p < v_c``.
    Rewards use the true (noise-free) ray distances.

    ## Starting State

    Pursuer and evader uniformly in free space (``uavsim.spawn.sample_spawns``) unless the
    scenario fixes them; heading ``U[0, 2 pi)``, speed ``v0`` (0); evader velocity
    ``U[-v_ex_max, v_ex_max] x U[-v_ey_max, v_ey_max]``. Random draws at reset, in this order
    from ``np_random``: obstacles (per-episode generator only), the noise seed (always),
    spawns, heading (unless fixed), evader vx then vy (those not fixed).

    ## Episode End

    ``info["outcome"]`` is one of: ``"collision"`` (the pursuer's disk touches an obstacle,
    also anywhere along the straight path of the step), ``"out_of_bounds"`` (the pursuer's
    centre leaves [0, w] x [0, h]), ``"captured"`` (``d_t <= capture_radius``), all three
    terminating, or ``"timeout"`` (step ``max_steps`` reached: truncated, not terminated).
    Precedence within one step: collision, then out of bounds, then capture, then timeout.
    ``info["is_success"]`` (outcome == "captured") is present on the final step only.

    ## Arguments

    ``PursuitEnv(scenario="simple", render_mode=None, render_size=600, **overrides)``:
    ``scenario`` is a bundled name, a JSON path, a dict or a ``Scenario``; ``overrides`` are
    the flat names of ``uavsim.params.OVERRIDES`` (e.g. ``noise=True, capture_radius=3``) plus
    ``obstacles``, ``generator``, ``pursuer_spawn``, ``evader_spawn``. ``render_mode`` is
    ``"rgb_array"`` or ``"human"``; ``render_size`` is the frame width in pixels.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 30}

    def __init__(self, scenario: Any = "simple", render_mode: str | None = None,
                 render_size: int = 600, **overrides: Any) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or None, "
                             f"got {render_mode!r}")
        self.render_mode = render_mode
        self.render_size = int(render_size)
        self.scenario: Scenario = load_scenario(scenario, **overrides)
        sc = self.scenario
        self._pp, self._ep, self._lp, self._rp = sc.pursuer, sc.evader, sc.lidar, sc.reward
        self._width, self._height = float(sc.arena.width), float(sc.arena.height)
        self._diag = math.hypot(self._width, self._height)
        self._per_episode = sc.generator is not None and sc.generator.per_episode
        self._offsets = ray_offsets(self._lp)
        self._forward = forward_index(self._lp)
        self._r_cap = float(self._lp.range)
        self._capture_radius = float(sc.episode.capture_radius)
        self._max_steps = int(sc.episode.max_steps)

        n = self._lp.n_rays
        v_e_max = self._v_e_max = math.hypot(self._ep.vx_max, self._ep.vy_max)
        low = np.array([0, 0, -1, 0, 0, 0, -1, 0] + [0] * n + [-1, 0, -1], dtype=np.float32)
        high = np.array([1, 1, 1, 1, 1, 1, 1, v_e_max / self._pp.v_max] + [1] * n + [1, 1, 1],
                        dtype=np.float32)
        self.observation_space = spaces.Box(low, high, dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self._obs_low, self._obs_high = low, high

        self.obstacles = obstacles_array(sc.obstacles)
        self._world: World | None = None
        if not self._per_episode:
            self._build(self.obstacles)
        self._renderer = None
        self._pursuer = PursuerState(0.0, 0.0, 0.0, 0.0)
        self._evader = EvaderState(0.0, 0.0, 0.0, 0.0)
        self._steps = 0
        self._outcome: str | None = None
        self._last_reward: float | None = None
        self._lidar_d: list[float] = [self._r_cap] * n
        self._pursuer_trail: list[tuple[float, float]] = []
        self._evader_trail: list[tuple[float, float]] = []
        self._noise_rng: np.random.Generator | None = None
        self._d_t = 0.0
        self._alpha = 0.0

    # ------------------------------------------------------------------ building blocks
    def _build(self, obstacles: np.ndarray) -> None:
        """A new Pymunk world for a new obstacle layout (never for a mere new episode)."""
        self.obstacles = obstacles_array(obstacles)
        self._world = World(self.obstacles, self._width, self._height, self._pp.radius, self._ep.radius)
        self._lidar = Lidar(self._world, self._lp, self._pp.v_max, self._pp.radius)
        self._evader_motion = EvaderMotion(self._world, self._ep, self.scenario.arena)

    def _check_action(self, action) -> tuple[float, float]:
        a = np.asarray(action)
        if a.shape != (2,):
            raise ValueError(f"action must have shape (2,) [lambda_theta, lambda_v], got shape "
                             f"{a.shape}: action={action!r}")
        if a.dtype.kind not in "biuf":
            raise ValueError(f"action must be numeric, got dtype {a.dtype}: action={action!r}")
        lt, lv = float(a[0]), float(a[1])
        if not (math.isfinite(lt) and math.isfinite(lv)):
            raise ValueError(f"action must be finite (no NaN/inf), got action={action!r}")
        # Gymnasium Box convention: out-of-range actions are clipped
        lt = -1.0 if lt < -1.0 else (1.0 if lt > 1.0 else lt)
        lv = -1.0 if lv < -1.0 else (1.0 if lv > 1.0 else lv)
        return lt, lv

    def _observe(self) -> np.ndarray:
        p, e = self._pursuer, self._evader
        w, h = self._width, self._height
        dx, dy = e.x - p.x, e.y - p.y
        beta = math.atan2(dy, dx)
        alpha = self._alpha = _wrap_pi(beta - p.theta)
        d_t = self._d_t = math.hypot(dx, dy)
        e_speed = math.hypot(e.vx, e.vy)
        inv_r = 1.0 / self._r_cap
        if self._lp.noise:
            noise = self._noise_rng.normal(0.0, self._lp.noise_sigma, len(self._lidar_d)).tolist()
            rays = [min(1.0, max(0.0, d * inv_r + z)) for d, z in zip(self._lidar_d, noise)]
        else:
            rays = [d * inv_r for d in self._lidar_d]
        obs = np.array([
            p.x / w, p.y / h, (p.theta % TWO_PI) / math.pi - 1.0, p.v / self._pp.v_max,
            e.x / w, e.y / h, (math.atan2(e.vy, e.vx) % TWO_PI) / math.pi - 1.0,
            e_speed / self._pp.v_max,
            *rays,
            beta / math.pi, d_t / self._diag, alpha / math.pi,
        ], dtype=np.float32)
        # Out of the box only for a pursuer outside the arena (the terminal out-of-bounds
        # step) or a fixed evader start velocity beyond (v_ex_max, v_ey_max): clip into it.
        if not (0.0 <= p.x <= w and 0.0 <= p.y <= h) or e_speed > self._v_e_max:
            np.clip(obs, self._obs_low, self._obs_high, out=obs)
        return obs

    def _info(self) -> dict[str, Any]:
        p, e = self._pursuer, self._evader
        return {"pursuer": (p.x, p.y, p.v, p.theta), "evader": (e.x, e.y, e.vx, e.vy),
                "lidar": np.array(self._lidar_d), "outcome": self._outcome}

    # ------------------------------------------------------------------ Gymnasium API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        rng = self.np_random
        if self._per_episode:
            self._build(draw_obstacles(self.scenario.generator, self.scenario.arena, rng))
        # Drawn whether or not noise is on, so switching noise leaves the episode unchanged.
        noise_seed = int(rng.integers(_NOISE_SEED_BOUND))
        self._noise_rng = np.random.default_rng(noise_seed) if self._lp.noise else None
        pursuer_xy, evader_xy = sample_spawns(self.scenario, self.obstacles, rng)
        ps, es = self._pp.spawn, self._ep.spawn
        heading = ps.heading if ps is not None and ps.heading is not None else rng.uniform(0.0, TWO_PI)
        evx = es.vx if es is not None and es.vx is not None else rng.uniform(-self._ep.vx_max, self._ep.vx_max)
        evy = es.vy if es is not None and es.vy is not None else rng.uniform(-self._ep.vy_max, self._ep.vy_max)

        p, e = self._pursuer, self._evader
        p.x, p.y, p.v, p.theta = float(pursuer_xy[0]), float(pursuer_xy[1]), float(self._pp.v0), float(heading) % TWO_PI
        e.x, e.y, e.vx, e.vy = float(evader_xy[0]), float(evader_xy[1]), float(evx), float(evy)
        self._world.place((p.x, p.y), (e.x, e.y))
        self._lidar.clearance.invalidate()
        self._lidar.clearance.refresh(p.x, p.y)
        self._evader_motion.reset()
        self._lidar_d = self._lidar.scan(p.x, p.y, p.theta)
        self._steps = 0
        self._outcome = None
        self._last_reward = None
        self._pursuer_trail = [(p.x, p.y)]
        self._evader_trail = [(e.x, e.y)]
        obs = self._observe()
        if self.render_mode == "human":
            self.render()
        return obs, self._info()

    def step(self, action):
        lambda_theta, lambda_v = self._check_action(action)
        d_last = self._d_t
        self._simulate(lambda_theta, lambda_v)
        obs = self._observe()
        terms = _reward.reward_terms(
            self._rp, outcome=self._outcome, d_last=d_last, d_now=self._d_t, alpha=self._alpha,
            lidar=self._lidar_d, lidar_range=self._r_cap, forward_ray=self._forward, speed=self._pursuer.v)
        reward = float(sum(terms.values()))
        terminated = self._outcome is not None and self._outcome != "timeout"
        truncated = self._outcome == "timeout"
        info = self._info()
        info["reward_terms"] = terms
        if terminated or truncated:
            info["is_success"] = self._outcome == "captured"
        self._last_reward = reward
        if self.render_mode == "human":
            self.render()
        return obs, reward, terminated, truncated, info

    def _simulate(self, lambda_theta: float, lambda_v: float) -> None:
        """Move both UAVs one step, cast the lidar, decide the outcome."""
        p, e, world = self._pursuer, self._evader, self._world
        x0, y0 = p.x, p.y
        pvx, pvy = pursuer_command(p, lambda_theta, lambda_v, self._pp)  # Eq. 7
        evx, evy = self._evader_motion.step(e, self.np_random)  # Eq. 8, 9
        contact = world.move((pvx, pvy), (evx, evy))
        p.x, p.y = x0 + pvx, y0 + pvy  # what Pymunk computed for the kinematic bodies
        e.x, e.y = e.x + evx, e.y + evy

        # Distance bounds from p' to the nearest obstacle surface decide two things: whether
        # rays can hit anything (distance < r_cap) and whether the swept check is needed
        # (distance <= v' + radius); Pymunk is asked only when the bounds leave one open.
        clear = self._lidar.clearance
        clear.moved(p.v)
        reach = p.v + self._pp.radius
        if clear.bound < self._r_cap <= clear.upper or clear.bound <= reach < clear.upper:
            clear.refresh(p.x, p.y)
        # No tunnelling (D): the whole straight path counts, not only the end point. Skipped
        # only when every obstacle surface is farther from p' than the path's reach.
        if not contact and clear.bound <= reach:
            contact = world.swept_hit(x0, y0, p.x, p.y)
        self._lidar_d = self._lidar.scan(p.x, p.y, p.theta)
        self._steps += 1
        self._pursuer_trail.append((p.x, p.y))
        self._evader_trail.append((e.x, e.y))

        if contact:
            self._outcome = "collision"
        elif not (0.0 <= p.x <= self._width and 0.0 <= p.y <= self._height):
            self._outcome = "out_of_bounds"
        elif math.hypot(e.x - p.x, e.y - p.y) <= self._capture_radius:
            self._outcome = "captured"
        elif self._steps >= self._max_steps:
            self._outcome = "timeout"
        else:
            self._outcome = None

    def set_state(self, pursuer: tuple[float, float, float, float] | None = None,
                  evader: tuple[float, float, float, float] | None = None) -> None:
        """Place the UAVs explicitly after ``reset`` (tests, demos): ``pursuer = (x, y, v, theta)``,
        ``evader = (x, y, vx, vy)``. Restarts the trails; draws nothing from ``np_random``."""
        p, e = self._pursuer, self._evader
        if pursuer is not None:
            p.x, p.y, p.v, p.theta = (float(c) for c in pursuer)
            p.theta %= TWO_PI
        if evader is not None:
            e.x, e.y, e.vx, e.vy = (float(c) for c in evader)
        self._world.place((p.x, p.y), (e.x, e.y))
        self._lidar.clearance.refresh(p.x, p.y)
        self._evader_motion.reset()
        self._lidar_d = self._lidar.scan(p.x, p.y, p.theta)
        self._d_t = math.hypot(e.x - p.x, e.y - p.y)
        self._pursuer_trail = [(p.x, p.y)]
        self._evader_trail = [(e.x, e.y)]

    # ------------------------------------------------------------------ rendering & records
    def snapshot(self) -> Snapshot:
        """The current state as a plain record for ``uavsim.render.Renderer``."""
        p, e = self._pursuer, self._evader
        return Snapshot(
            step=self._steps, pursuer=(p.x, p.y, p.v, p.theta), evader=(e.x, e.y, e.vx, e.vy),
            lidar=np.array(self._lidar_d),
            lidar_angles=np.array([p.theta + off for off in self._offsets]),
            obstacles=self.obstacles.copy(),
            pursuer_trail=np.array(self._pursuer_trail, dtype=np.float64).reshape(-1, 2),
            evader_trail=np.array(self._evader_trail, dtype=np.float64).reshape(-1, 2),
            distance=math.hypot(e.x - p.x, e.y - p.y), outcome=self._outcome, reward=self._last_reward)

    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array' "
                            "or 'human' to PursuitEnv / gymnasium.make.")
            return None
        if self._renderer is None:
            from .render import Renderer  # lazy: pygame only when rendering

            self._renderer = Renderer(self.scenario, self.render_size)
        frame = self._renderer.draw(self.snapshot())
        if self.render_mode == "rgb_array":
            return frame
        self._renderer.show(frame)
        return None

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
