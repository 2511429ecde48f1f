"""The scripted pursuit policy: the same actions as its original formula, read through the layout."""
from __future__ import annotations

import math

import numpy as np
import pytest

from uavsim.env import PursuitEnv
from uavsim.geometry import wrap_pi
from uavsim.lidar import ray_offsets
from uavsim.policies import PursuitPolicy, pure_pursuit, pursuit_policy


def reference_pursuit(scenario, avoid_gain=15.0):
    """The controller as first written, with hard-coded indices (rays obs[8:8+n], alpha obs[-1])."""
    offsets = np.asarray(ray_offsets(scenario.lidar), dtype=float)
    n, r_cap, dtheta_max = scenario.lidar.n_rays, scenario.lidar.range, scenario.pursuer.dtheta_max
    forward = int(np.argmin(np.abs(offsets)))

    def act(obs):
        alpha = float(obs[-1]) * np.pi
        d = np.clip(np.asarray(obs[8:8 + n], dtype=float), 0.0, 1.0) * r_cap
        push = np.where(d < r_cap, 1.0 / np.maximum(d, 0.5) - 1.0 / r_cap, 0.0) * avoid_gain
        gx = math.cos(alpha) - float(np.sum(push * np.cos(offsets)))
        gy = math.sin(alpha) - float(np.sum(push * np.sin(offsets)))
        throttle = 1.0 if d[forward] > 0.4 * r_cap else -1.0
        return np.array([np.clip(math.atan2(gy, gx) / dtheta_max, -1.0, 1.0), throttle], dtype=np.float32)

    return act


@pytest.mark.parametrize("scenario, overrides", [("simple", {}), ("generated-1000", {}), ("complex", {"noise": True}),
                                                 ("simple", {"n_rays": 5, "fov_deg": 180.0})])
def test_pursuit_policy_acts_exactly_as_its_reference(scenario, overrides):
    env = PursuitEnv(scenario, **overrides)
    policy, ref = pursuit_policy(env.scenario), reference_pursuit(env.scenario)
    outcomes = []
    for seed in range(6):
        obs, _ = env.reset(seed=seed)
        done = False
        while not done:
            a = policy(obs)
            assert a.dtype == np.float32 and a.tobytes() == ref(obs).tobytes()
            obs, _, term, trunc, info = env.step(a)
            done = term or trunc
        outcomes.append(info["outcome"])
    if scenario == "simple" and not overrides:
        assert outcomes.count("captured") >= 4, outcomes


def test_pure_pursuit_turns_toward_the_evader_at_full_throttle():
    env = PursuitEnv("simple")
    chase = pure_pursuit(env.scenario)
    assert chase.pure
    obs, info = env.reset(seed=0)
    for _ in range(50):
        (px, py, _, theta), (ex, ey) = info["pursuer"], info["evader"][:2]
        alpha = wrap_pi(math.atan2(ey - py, ex - px) - theta)
        want = np.array([min(1.0, max(-1.0, alpha / (math.pi / 6))), 1.0], np.float32)
        assert chase.from_state(info["pursuer"], info["evader"]).tobytes() == want.tobytes()
        np.testing.assert_allclose(chase(obs), want, atol=1e-5)  # alpha read back from float32
        obs, _, term, trunc, info = env.step(want)
        if term or trunc:
            break


def test_policy_module_reads_the_observation_only_through_the_layout():
    import inspect

    import uavsim.policies

    source = inspect.getsource(uavsim.policies)
    assert "obs[8" not in source and "obs[-1]" not in source
    assert isinstance(pursuit_policy(PursuitEnv().scenario), PursuitPolicy)
