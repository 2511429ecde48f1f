"""``PursuitEnv``: the Gymnasium env, a thin shell over world, lidar, dynamics and reward.

``step`` follows a fixed template (highway-env's): simulate -> observe -> reward ->
terminated -> truncated -> info. Each phase reads the simulation state and what ``step``
hands it explicitly; none leaves values behind for another.
"""
from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.error import ResetNeeded

from . import reward as _reward
from .dynamics import Evader, Pursuer
from .geometry import TWO_PI, Sight, line_of_sight, obstacles_array
from .lidar import Lidar, forward_index, ray_offsets
from .observation import ObservationLayout
from .params import Scenario
from .scenario import ScenarioError, episode_obstacles, load_scenario, varies_per_episode
from .scenario.spawn import sample_spawns
from .snapshot import Snapshot
from .world import World

_NOISE_SEED_BOUND = 2**62
"""Noise generator seeds are drawn from np_random as integers in [0, 2**62) (a bound that fits
int64 keeps the draw on NumPy's fast path)."""
TERMINAL_OUTCOMES = ("captured", "collision", "out_of_bounds")
RESET_OPTIONS: tuple[str, ...] = ()
"""The keys ``reset(options=...)`` accepts (none yet); any other key raises ``ValueError``."""
REWARD_CONSTANTS = {"terminal": ("k_T",), "distance": ("k_D",), "angle": ("k_theta",),
                    "obstacle": ("k_obs", "r_clip"), "line": ("k_line", "d_thr"), "speed": ("k_V", "v_c")}
"""The ``reward`` section's constants behind each term, for the message when a term is not finite."""


def _check_render_size(render_size: Any) -> int:
    try:
        size = int(render_size)
        ok = size == render_size and size > 0 and not isinstance(render_size, bool)
    except (TypeError, ValueError, OverflowError):
        ok = False
    if not ok:
        raise ValueError(f"render_size must be a positive whole number (the arena's width in pixels), "
                         f"got {render_size!r}")
    return size


class PursuitEnv(gym.Env):
    """A pursuer UAV chases a randomly moving evader among circular obstacles (MPTD3 paper).

    The pursuer steers by changing its heading and speed (Eq. 7); the evader moves in straight
    lines, bounces off the arena edges (Eq. 8) and turns away from obstacles it senses (Eq. 9).
    The pursuer sees obstacles only through a 9-ray lidar. Every equation and default is in
    docs/MODEL.md; the scenario (arena, obstacles, constants) comes from
    ``uavsim.scenario.load_scenario``.

    ## Action Space

    ``Box(-1, 1, (2,), float32)``: ``[lambda_theta, lambda_v]`` (the paper's order, angle first).
    ``theta' = (theta + lambda_theta * dtheta_max) mod 2 pi``,
    ``v' = clip(v + lambda_v * dv_max, 0, v_p_max)``, then the pursuer moves ``v'`` along
    ``theta'``. Out-of-range actions are clipped into [-1, 1]; an action of the wrong shape or
    containing NaN/inf raises ``ValueError``.

    ## Observation Space

    ``Box(low, high, (11 + n_rays,), float32)``, 20 entries with the default 9 rays (Eq. 1-6),
    described by ``env.unwrapped.layout`` (``uavsim.observation.ObservationLayout``: names,
    indices and bounds):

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

    Pursuer and evader uniformly in free space (``uavsim.scenario.spawn.sample_spawns``) unless the
    scenario fixes them; heading ``U[0, 2 pi)``, speed ``v0`` (0); evader velocity
    ``U[-v_ex_max, v_ex_max] x U[-v_ey_max, v_ey_max]``. Random draws at reset, in this order
    from ``np_random``: obstacles (per-episode generator or family of layouts only), the noise seed (always),
    spawns, heading (unless fixed), evader vx then vy (those not fixed).

    ## Episode End

    ``info["outcome"]`` is one of: ``"collision"`` (the pursuer's disk touches an obstacle,
    also anywhere along the straight path of the step), ``"out_of_bounds"`` (the pursuer's
    centre leaves [0, w] x [0, h]), ``"captured"`` (``d_t <= capture_radius``), all three
    terminating, or ``"timeout"`` (step ``max_steps`` reached: truncated, not terminated).
    Precedence within one step: collision, then out of bounds, then capture, then timeout.
    ``info["is_success"]`` (outcome == "captured") is present on the final step only.
    After the final step (and before the first reset) ``step`` raises
    ``gymnasium.error.ResetNeeded`` until ``reset`` is called. A reward or observation that
    would not be finite (constants so large that floats overflow) raises
    ``uavsim.scenario.ScenarioError`` naming the constants, instead of reaching a replay buffer.

    ## Arguments

    ``PursuitEnv(scenario="simple", render_mode=None, render_size=600, **overrides)``:
    ``scenario`` is a bundled name, a JSON path, a dict or a ``Scenario``; ``overrides`` are
    the flat names of ``uavsim.params.OVERRIDES`` (e.g. ``noise=True, capture_radius=3``) plus
    ``obstacles``, ``generator``, ``pursuer_spawn``, ``evader_spawn``. ``render_mode`` is
    ``"rgb_array"`` or ``"human"`` (a window; on a machine without a display it warns once and
    shows nothing, as Gymnasium's own envs do); ``render_size`` is the arena's width in pixels (a positive
    whole number); frames add a side panel (HUD, legend) on the right, see
    ``env.renderer.frame_shape``. ``reset(seed=None, options=None)`` accepts no options yet: any key in
    ``options`` raises ``ValueError`` naming it.

    ## Version History

    * v0: initial version (the MPTD3 paper's task: Eq. 1-17; 9 rays over 360 deg; reward terms
      in ``info["reward_terms"]``; swept collision check; per-episode obstacle generators).
      Internal redesigns since (observation layout object, one entity per UAV, the fast path
      behind ``uavsim.chipmunk.FAST``) left every seeded episode bit-identical, so the version
      stays v0. Misuse that used to pass silently now raises: ``step`` before ``reset`` or
      after the final step, unknown ``reset`` options, ``render_size <= 0``, a non-finite
      reward or observation.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 30}

    def __init__(self, scenario: Any = "simple", render_mode: str | None = None,
                 render_size: int = 600, **overrides: Any) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or None, "
                             f"got {render_mode!r}")
        self.render_mode = render_mode
        self.render_size = _check_render_size(render_size)
        self.scenario: Scenario = load_scenario(scenario, **overrides)
        sc = self.scenario
        self._pp, self._ep, self._lp, self._rp = sc.pursuer, sc.evader, sc.lidar, sc.reward
        self._width, self._height = float(sc.arena.width), float(sc.arena.height)
        self._per_episode = varies_per_episode(sc)
        self._offsets = ray_offsets(self._lp)
        self._forward = forward_index(self._lp)
        self._r_cap = float(self._lp.range)
        self._capture_radius = float(sc.episode.capture_radius)
        self._max_steps = int(sc.episode.max_steps)

        self.layout = ObservationLayout.for_scenario(sc)
        self.observation_space = self.layout.space()
        self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)

        self._guide = None
        if sc.guide is not None:  # beyond the paper: the target entries describe a planned waypoint
            from .guide import MemoryGuide

            self._guide = MemoryGuide(sc)
            self._path_step = float(self._pp.v_max) + math.hypot(self._ep.vx_max, self._ep.vy_max)
            """The most one step can shorten or lengthen the path (``shaping = "path"``)."""
        self._path_shaping = sc.guide is not None and sc.guide.shaping == "path"
        self._path_last = 0.0

        self.obstacles = obstacles_array(sc.obstacles)
        self._world: World | None = None
        self._pursuer: Pursuer | None = None
        self._evader: Evader | None = None
        if not self._per_episode:
            self._build(self.obstacles)
        self._renderer = None
        self._noise_rng: np.random.Generator | None = None
        self._needs_reset = True
        """Before the first reset and after an episode's last step: ``step`` refuses to run."""
        # the episode's record, for info, the snapshot and the renderer
        self._steps = 0
        self._outcome: str | None = None
        self._last_reward: float | None = None
        self._ranges: list[float] = [self._r_cap] * self._lp.n_rays
        self._pursuer_trail: list[tuple[float, float]] = []
        self._evader_trail: list[tuple[float, float]] = []

    # ------------------------------------------------------------------ building blocks
    def _build(self, obstacles: np.ndarray) -> None:
        """A new Pymunk world and its two UAVs for a new obstacle layout (never for a mere
        new episode)."""
        self.obstacles = obstacles_array(obstacles)
        self._world = World(self.obstacles, self._width, self._height, self._pp.radius, self._ep.radius)
        self._lidar = Lidar(self._world, self._lp)
        self._pursuer = Pursuer(self._pp, self._world, self._r_cap)
        self._evader = Evader(self._ep, self.scenario.arena, self._world)

    def _check_action(self, action) -> tuple[float, float]:
        a = np.asarray(action)
        if a.shape != (2,):
            raise ValueError(f"action must have shape (2,) [lambda_theta, lambda_v], got shape "
                             f"{a.shape}: action={action!r}")
        if a.dtype.kind not in "biuf":
            raise ValueError(f"action must be numeric, got dtype {a.dtype}: action={action!r}")
        lt, lv = a.tolist()  # Python numbers, the same values as float(a[0]), float(a[1])
        lt, lv = float(lt), float(lv)
        if not (math.isfinite(lt) and math.isfinite(lv)):
            raise ValueError(f"action must be finite (no NaN/inf), got action={action!r}")
        # Gymnasium Box convention: out-of-range actions are clipped
        lt = -1.0 if lt < -1.0 else (1.0 if lt > 1.0 else lt)
        lv = -1.0 if lv < -1.0 else (1.0 if lv > 1.0 else lv)
        return lt, lv

    # ------------------------------------------------------------------ Gymnasium API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        unknown = sorted(set(options or ()) - set(RESET_OPTIONS), key=str)
        if unknown:
            raise ValueError(f"reset(options=...): unknown option(s) {', '.join(map(repr, unknown))}; "
                             f"PursuitEnv.reset accepts {list(RESET_OPTIONS) or 'no options'}")
        super().reset(seed=seed)
        rng = self.np_random
        if self._per_episode:
            self._build(episode_obstacles(self.scenario, rng))  # a failed draw's error names the map
        # Drawn whether or not noise is on, so switching noise leaves the episode unchanged.
        noise_seed = int(rng.integers(_NOISE_SEED_BOUND))
        self._noise_rng = np.random.default_rng(noise_seed) if self._lp.noise else None
        pursuer_xy, evader_xy = sample_spawns(self.scenario, self.obstacles, rng)
        ps, es = self._pp.spawn, self._ep.spawn
        heading = ps.heading if ps is not None and ps.heading is not None else rng.uniform(0.0, TWO_PI)
        evx = es.vx if es is not None and es.vx is not None else rng.uniform(-self._ep.vx_max, self._ep.vx_max)
        evy = es.vy if es is not None and es.vy is not None else rng.uniform(-self._ep.vy_max, self._ep.vy_max)
        self._pursuer.place(float(pursuer_xy[0]), float(pursuer_xy[1]), float(self._pp.v0), float(heading))
        self._evader.place(float(evader_xy[0]), float(evader_xy[1]), float(evx), float(evy))
        self._steps, self._outcome, self._last_reward = 0, None, None
        ranges, sight = self._sense()
        self._start_record(ranges)
        obs = self._observe(sight, ranges)
        if self._guide is not None:
            self._guide.reset()
            obs = self._guided(obs)
        self._needs_reset = False
        if self.render_mode == "human":
            self.render()
        return obs, self._info(None, ranges)

    def step(self, action):
        if self._needs_reset:
            self._refuse_step()
        lambda_theta, lambda_v = self._check_action(action)
        p, e = self._pursuer, self._evader
        d_last = math.hypot(e.x - p.x, e.y - p.y)  # before the move: the distance term (Eq. 11)
        collided = self._simulate(lambda_theta, lambda_v)
        self._steps += 1
        ranges, sight = self._sense()  # at the new pose
        obs = self._observe(sight, ranges)
        outcome = self._outcome_of(collided, sight.distance, self._steps)
        d_now, alpha = sight.distance, sight.alpha
        if self._guide is not None:
            path_last = self._path_last
            obs = self._guided(obs)
            if self._path_shaping:  # the distance and angle terms on the guide (uavsim.guide)
                g = self._guide.current
                gain = min(max(path_last - g.path, -self._path_step), self._path_step)
                d_last, d_now, alpha = g.path + gain, g.path, g.alpha
        terms = _reward.reward_terms(params=self._rp, outcome=outcome, d_last=d_last, d_now=d_now,
                                     alpha=alpha, lidar=ranges, lidar_range=self._r_cap,
                                     forward_ray=self._forward, speed=p.v)
        reward = float(sum(terms.values()))
        if not math.isfinite(reward):
            self._refuse_non_finite_reward(terms)
        terminated = outcome in TERMINAL_OUTCOMES
        truncated = outcome == "timeout"
        self._needs_reset = terminated or truncated
        info = self._info(outcome, ranges)
        info["reward_terms"] = terms
        if terminated or truncated:
            info["is_success"] = outcome == "captured"
        self._record(ranges, outcome, reward)
        if self.render_mode == "human":
            self.render()
        return obs, reward, terminated, truncated, info

    # ------------------------------------------------------------------ the phases of a step
    def _simulate(self, lambda_theta: float, lambda_v: float) -> bool:
        """Move both UAVs one step (Eq. 7, Eq. 8-9, one Pymunk step); True if the pursuer's
        disk touched an obstacle, at the end point or anywhere along the straight path of the
        step (no tunnelling: a choice of ours, the paper does not say)."""
        p, e = self._pursuer, self._evader
        x0, y0 = p.x, p.y
        p.steer(lambda_theta, lambda_v)  # Eq. 7
        e.steer(self.np_random)  # Eq. 8, 9
        contact = self._world.step()
        p.moved()
        e.moved()
        # The swept check is skipped only when every obstacle surface is surely farther from
        # p' than the path's reach v' + radius.
        return contact or (p.clearance.may_be_within(p.v + self._pp.radius) and self._world.swept_hit(x0, y0, p.x, p.y))

    def _sense(self) -> tuple[list[float], Sight]:
        """What the pursuer senses at its pose: the true lidar distances, and the evader."""
        p, e = self._pursuer, self._evader
        return self._lidar.scan(p.x, p.y, p.theta, p.clearance), line_of_sight(p.x, p.y, p.theta, e.x, e.y)

    def _outcome_of(self, collided: bool, distance: float, steps: int) -> str | None:
        """This step's outcome, by precedence: collision, out of bounds, capture, timeout
        (``steps``: the steps taken in the episode, this one included)."""
        p = self._pursuer
        if collided:
            return "collision"
        if not (0.0 <= p.x <= self._width and 0.0 <= p.y <= self._height):
            return "out_of_bounds"
        if distance <= self._capture_radius:
            return "captured"
        if steps >= self._max_steps:
            return "timeout"
        return None

    def _observe(self, sight: Sight, ranges: list[float]) -> np.ndarray:
        p, e = self._pursuer, self._evader
        # Every entry is finite when these are (a sum of floats is finite only if each one is),
        # and this costs a fraction of a numpy isfinite over the observation.
        if not math.isfinite(p.x + p.y + p.v + p.theta + e.x + e.y + e.vx + e.vy + sight.distance + sight.alpha):
            self._refuse_non_finite_state()
        return self.layout.build(p, e, sight, ranges, self._noise_rng)

    def _guided(self, obs: np.ndarray) -> np.ndarray:
        """``obs`` with the memory guide's waypoint in its target entries (``uavsim.guide``)."""
        p, e = self._pursuer, self._evader
        g = self._guide.update(obs, (p.x, p.y, p.v, p.theta), (e.x, e.y))
        self._path_last = g.path
        return self._guide.rewrite(obs, g)

    def _info(self, outcome: str | None, ranges: list[float]) -> dict[str, Any]:
        p, e = self._pursuer, self._evader
        info = {"pursuer": (p.x, p.y, p.v, p.theta), "evader": (e.x, e.y, e.vx, e.vy),
                "lidar": np.array(ranges), "outcome": outcome}
        if self._guide is not None and self._guide.current is not None:
            g = self._guide.current
            info["guide"] = {"waypoint": g.waypoint, "path": g.path}
        return info

    # ------------------------------------------------------------------ refusals
    def _refuse_step(self) -> None:
        if self._pursuer is None or not self._pursuer_trail:
            raise ResetNeeded("PursuitEnv.step() called before reset(); call env.reset() first")
        raise ResetNeeded(f"PursuitEnv.step() called after the episode ended (outcome {self._outcome!r}) "
                          "without reset(); call env.reset() to start the next episode")

    def _refuse_non_finite_reward(self, terms: dict[str, float]) -> None:
        self._needs_reset = True
        rp, bad = self._rp, [name for name, value in terms.items() if not math.isfinite(value)]
        bad = bad or list(terms)  # every term finite, their sum not: all of them share the blame
        constants = ", ".join(f"reward.{c} = {getattr(rp, c)!r}" for name in bad for c in REWARD_CONSTANTS[name])
        raise ScenarioError(self.scenario.name, "reward",
                            f"the reward is not finite at step {self._steps}: term(s) "
                            f"{', '.join(f'{n} = {terms[n]!r}' for n in bad)} overflow with {constants}; "
                            "lower these constants")

    def _refuse_non_finite_state(self) -> None:
        self._needs_reset = True
        p, e, ep, pp = self._pursuer, self._evader, self._ep, self._pp
        raise ScenarioError(self.scenario.name, "",
                            f"the state left floating-point range at step {self._steps} (pursuer {p.state()}, "
                            f"evader {e.state()}), so the observation would not be finite: the constants are "
                            f"too large (evader.vx_max = {ep.vx_max!r}, evader.vy_max = {ep.vy_max!r}, "
                            f"pursuer.v_max = {pp.v_max!r}, pursuer.dv_max = {pp.dv_max!r}); lower them")

    # ------------------------------------------------------------------ the episode record
    def _start_record(self, ranges: list[float]) -> None:
        p, e = self._pursuer, self._evader
        self._ranges = ranges
        self._pursuer_trail = [(p.x, p.y)]
        self._evader_trail = [(e.x, e.y)]

    def _record(self, ranges: list[float], outcome: str | None, reward: float) -> None:
        p, e = self._pursuer, self._evader
        self._ranges, self._outcome, self._last_reward = ranges, outcome, reward
        self._pursuer_trail.append((p.x, p.y))
        self._evader_trail.append((e.x, e.y))

    def set_state(self, pursuer: tuple[float, float, float, float] | None = None,
                  evader: tuple[float, float, float, float] | None = None) -> None:
        """Place the UAVs explicitly after ``reset`` (tests, demos): ``pursuer = (x, y, v, theta)``,
        ``evader = (x, y, vx, vy)``; the one left None stays where it is, at rest in the physics.
        Restarts the trails; draws nothing from ``np_random``."""
        p, e = self._pursuer, self._evader
        p.place(*(float(c) for c in (pursuer if pursuer is not None else p.state())))
        e.place(*(float(c) for c in (evader if evader is not None else e.state())))
        self._start_record(self._sense()[0])

    # ------------------------------------------------------------------ rendering
    def snapshot(self) -> Snapshot:
        """The current state as a plain record for ``uavsim.render.Renderer``."""
        p, e = self._pursuer, self._evader
        return Snapshot(
            step=self._steps, pursuer=p.state(), evader=e.state(),
            lidar=np.array(self._ranges),
            lidar_angles=np.array([p.theta + off for off in self._offsets]),
            obstacles=self.obstacles.copy(),
            pursuer_trail=np.array(self._pursuer_trail, dtype=np.float64).reshape(-1, 2),
            evader_trail=np.array(self._evader_trail, dtype=np.float64).reshape(-1, 2),
            distance=math.hypot(e.x - p.x, e.y - p.y), outcome=self._outcome, reward=self._last_reward,
            waypoint=None if self._guide is None or self._guide.current is None else self._guide.current.waypoint)

    @property
    def renderer(self):
        """The ``uavsim.render.Renderer`` behind ``render()`` (created on first use): set its
        ``episode_label``, ``show_lidar`` or ``help_text``, read its ``frame_shape``. Frames are
        ``render_size`` (the arena's width) plus a side panel wide; see ``uavsim.render``."""
        if self._renderer is None:
            from .render import Renderer  # lazy: pygame only when rendering

            self._renderer = Renderer(self.scenario, self.render_size, fps=self.metadata["render_fps"])
        return self._renderer

    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array' "
                            "or 'human' to PursuitEnv / gymnasium.make.")
            return None
        if self.render_mode == "human" and not self.renderer.can_show():
            return None  # no display: warned once, nothing to draw for
        frame = self.renderer.draw(self.snapshot())
        if self.render_mode == "rgb_array":
            return frame
        self._renderer.show(frame)
        return None

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
