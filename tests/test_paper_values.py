"""The simulator's defaults are the paper's: every constant of Table 1 and of the model's
decisions written out as its literal number, checked in the scenario defaults, in the bundled
maps, and where it acts in an episode (expected values worked out by hand).

Table 1: r_cap 15, v_p_max 2, dv_max 0.5, dtheta_max pi/6, v_ex_max = v_ey_max = 1
(v_e_max sqrt 2), h = w = 300, k_T 10, k_D 0.05, k_obs 1.5, k_Theta 0.2, d_thr 10,
r_clip 0.5, v_c 0.5, k_V 0.2, T 500. Decisions (D): 9 rays over 360 degrees, walls unseen,
lidar noise sigma 0.05, k_line = k_Theta = 0.2, capture radius 5, UAV radius 1, v0 0,
evader sense range 15, spawn clearance 5, spawn separation 30.
"""
import math

import gymnasium as gym
import numpy as np
import pytest

import uavsim  # noqa: F401  (registers the env)
from uavsim.params import Scenario

PAPER = {
    "arena": {"width": 300.0, "height": 300.0},
    "pursuer": {"v_max": 2.0, "dv_max": 0.5, "dtheta_max": math.pi / 6, "radius": 1.0, "v0": 0.0},
    "evader": {"vx_max": 1.0, "vy_max": 1.0, "sense_range": 15.0, "radius": 1.0},
    "lidar": {"n_rays": 9, "range": 15.0, "fov_deg": 360.0, "detect_walls": False, "noise": False,
              "noise_sigma": 0.05},
    "reward": {"k_T": 10.0, "k_D": 0.05, "k_theta": 0.2, "k_obs": 1.5, "r_clip": 0.5, "k_line": 0.2, "d_thr": 10.0,
               "k_V": 0.2, "v_c": 0.5},
    "episode": {"capture_radius": 5.0, "max_steps": 500, "spawn_clearance": 5.0, "min_spawn_separation": 30.0},
}


def _check(scenario):
    for section, values in PAPER.items():
        for name, value in values.items():
            assert getattr(getattr(scenario, section), name) == value, f"{section}.{name}"


def test_scenario_defaults_are_the_papers():
    _check(Scenario())


@pytest.mark.parametrize("name", ["simple", "complex"])
def test_bundled_maps_keep_the_papers_constants(name):
    _check(gym.make("uavsim/Pursuit-v0", scenario=name).unwrapped.scenario)


def make(**overrides):
    return gym.make("uavsim/Pursuit-v0", scenario="simple", **overrides)


def fixed(obstacles=(), pursuer=(150.0, 150.0, 0.0), evader=(250.0, 250.0, 0.0, 0.0), **overrides):
    env = make(obstacles=list(obstacles), pursuer_spawn=dict(zip(("x", "y", "heading"), pursuer)),
               evader_spawn=dict(zip(("x", "y", "vx", "vy"), evader)), **overrides)
    return env, env.reset(seed=0)


def test_spaces_are_20_observations_and_2_actions_in_the_unit_box():
    env = make()
    assert env.observation_space.shape == (20,)  # 11 + 9 rays
    assert env.observation_space.high[7] == pytest.approx(math.sqrt(2) / 2)  # o8 = v_e / v_p_max <= sqrt 2 / 2
    np.testing.assert_array_equal(env.action_space.low, [-1, -1])
    np.testing.assert_array_equal(env.action_space.high, [1, 1])


def test_pursuer_dynamics_use_dv_0_5_dtheta_pi_6_and_v_max_2():
    env, _ = fixed()
    _, _, _, _, info = env.step([1.0, 1.0])
    x, y, v, theta = info["pursuer"]
    assert (v, theta) == pytest.approx((0.5, math.pi / 6))
    assert (x, y) == pytest.approx((150 + 0.5 * math.cos(math.pi / 6), 150 + 0.5 * math.sin(math.pi / 6)))
    speeds = [env.step([0.0, 1.0])[4]["pursuer"][2] for _ in range(4)]
    assert speeds == pytest.approx([1.0, 1.5, 2.0, 2.0])


def test_capture_within_5_ends_with_plus_10():
    # evader still at 30 (the least separation allowed); the pursuer accelerates 0.5 per step
    # to 2: after k >= 4 steps it has flown 3 + 2 (k - 3), so d_t = 7 at step 13 and 5 at step 14
    env, _ = fixed(evader=(180.0, 150.0, 0.0, 0.0))
    for step in range(1, 14):
        _, _, terminated, _, info = env.step([0.0, 1.0])
        assert not terminated, step
    _, reward, terminated, truncated, info = env.step([0.0, 1.0])
    assert info["outcome"] == "captured" and terminated and not truncated
    assert info["reward_terms"]["terminal"] == 10.0


def test_fixed_spawns_closer_than_30_apart_or_5_to_an_obstacle_are_rejected():
    fixed(evader=(180.0, 150.0, 0.0, 0.0), obstacles=[(157.0, 150.0, 2.0)])  # exactly 30 and 5: allowed
    with pytest.raises(ValueError, match="30"):
        fixed(evader=(179.9, 150.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="5"):
        fixed(obstacles=[(156.9, 150.0, 2.0)])


def test_collision_ends_with_minus_10():
    # obstacle of radius 2 centred 9.5 ahead: after 0.5, 1.5, 3, 5, 7 flown the centre gap is
    # 9, 8, 6.5, 4.5, 2.5; the pursuer (radius 1) hits it on step 5
    env, _ = fixed(obstacles=[(159.5, 150.0, 2.0)])
    steps = [env.step([0.0, 1.0]) for _ in range(5)]
    assert [s[4]["outcome"] for s in steps] == [None] * 4 + ["collision"]
    _, _, terminated, _, info = steps[-1]
    assert terminated and info["reward_terms"]["terminal"] == -10.0


def test_lidar_has_9_rays_of_range_15_and_ray_5_along_the_heading():
    env, (obs, info) = fixed(obstacles=[(160.0, 150.0, 2.0)])
    np.testing.assert_allclose(info["lidar"], [15, 15, 15, 15, 8, 15, 15, 15, 15])
    np.testing.assert_allclose(obs[8:17], np.array([15, 15, 15, 15, 8, 15, 15, 15, 15]) / 15, rtol=1e-6)


def test_reward_terms_in_open_space():
    # evader 100 straight ahead, stationary; no obstacles: every ray reads r_cap = 15
    env, _ = fixed(evader=(250.0, 150.0, 0.0, 0.0))
    _, reward, _, _, info = env.step([0.0, -1.0])  # stay: v = 0
    terms = info["reward_terms"]
    assert terms["angle"] == pytest.approx(0.2 / math.pi * (math.pi / 2))  # alpha = 0
    assert terms["line"] == pytest.approx(0.2 * (15 - 10) / 10)
    assert terms["speed"] == pytest.approx(-0.2 * (0.5 - 0.0))
    assert terms["distance"] == pytest.approx(0.0) and terms["obstacle"] == 0.0 and terms["terminal"] == 0.0
    assert reward == pytest.approx(0.1 + 0.1 - 0.1)
    _, reward, _, _, info = env.step([0.0, 1.0])  # v = 0.5 = v_c: no speed penalty; 0.5 closer
    assert info["reward_terms"]["speed"] == 0.0
    assert info["reward_terms"]["distance"] == pytest.approx(0.05 * 0.5)
    env, _ = fixed(evader=(150.0, 250.0, 0.0, 0.0))  # evader 90 degrees to the left
    _, _, _, _, info = env.step([0.0, -1.0])
    assert info["reward_terms"]["angle"] == pytest.approx(0.0, abs=1e-12)


def test_obstacle_and_line_terms_near_an_obstacle():
    # obstacle surface 9 ahead; after 0.5, 1.5, 3, 5, 7 flown ray 5 reads 8.5, 7.5, 6, 4, 2
    env, _ = fixed(obstacles=[(161.0, 150.0, 2.0)])
    terms = [env.step([0.0, 1.0])[4]["reward_terms"] for _ in range(5)]
    assert terms[3]["obstacle"] == pytest.approx(-1.5 * (1 / 4 - 1 / 15))  # -0.275
    assert terms[3]["line"] == pytest.approx(0.2 * (4 - 10) / 10)
    assert terms[4]["obstacle"] == pytest.approx(-0.5)  # -1.5 (1/2 - 1/15) = -0.65, clipped at -r_clip
    assert terms[4]["line"] == pytest.approx(0.2 * (2 - 10) / 10)


def test_timeout_at_step_500_is_a_truncation():
    env, _ = fixed(evader=(250.0, 150.0, 0.0, 0.0))
    for step in range(1, 500):
        _, _, terminated, truncated, _ = env.step([0.0, -1.0])
        assert not (terminated or truncated), step
    _, _, terminated, truncated, info = env.step([0.0, -1.0])
    assert truncated and not terminated and info["outcome"] == "timeout"


def test_evader_turns_away_within_15_of_an_obstacle_surface():
    # evader at x = 190 moving +1 towards a radius-10 obstacle at x = 220: its surface distance
    # is 20 - k after k steps; it redraws (Eq. 9) on the step that starts at distance 15
    env, _ = fixed(obstacles=[(220.0, 150.0, 10.0)], pursuer=(50.0, 50.0, 0.0), evader=(190.0, 150.0, 1.0, 0.0))
    velocities = [env.step([0.0, -1.0])[4]["evader"][2:] for _ in range(6)]
    assert velocities[:5] == [(1.0, 0.0)] * 5
    vx, vy = velocities[5]
    assert -1.0 <= vx < 0.0 and 0.0 <= vy <= 1.0  # vx > 0 -> U(-1, 0); vy = 0 -> U(0, 1)


def test_evader_speed_components_within_1():
    env = make()
    v = np.array([env.reset(seed=s)[1]["evader"][2:] for s in range(300)])
    assert np.abs(v).max() <= 1.0 and np.abs(v).max() > 0.99
    assert np.abs(v.mean(axis=0)).max() < 0.1  # U[-1, 1]: mean 0


def test_lidar_noise_sigma_0_05():
    env, (obs, info) = fixed(obstacles=[(160.0, 150.0, 2.0)], noise=True)
    readings = [obs[12]]
    for _ in range(399):
        obs, _, _, _, info = env.step([0.0, -1.0])
        readings.append(obs[12])
        assert info["lidar"][4] == pytest.approx(8.0)  # the true distance, unchanged
    noise = np.array(readings) - 8 / 15
    assert abs(noise.mean()) < 0.01
    assert noise.std() == pytest.approx(0.05, rel=0.1)


def test_random_spawns_keep_clearance_5_and_separation_30():
    env = make()
    obstacles = env.unwrapped.obstacles
    for seed in range(200):
        _, info = env.reset(seed=seed)
        (px, py), (ex, ey) = info["pursuer"][:2], info["evader"][:2]
        assert math.hypot(px - ex, py - ey) >= 30.0
        for x, y in ((px, py), (ex, ey)):
            assert min(x, y, 300 - x, 300 - y) >= 5.0
            gaps = np.hypot(obstacles[:, 0] - x, obstacles[:, 1] - y) - obstacles[:, 2]
            assert gaps.min() >= 5.0
