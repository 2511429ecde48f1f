"""Each reward term against its equation (Eq. 10-17), by hand, in hand-built situations."""
from __future__ import annotations

import math

import numpy as np
import pytest

from uavsim.env import PursuitEnv
from uavsim.params import REWARD_TERMS, RewardParams
from uavsim.reward import reward_terms

P = RewardParams()
R = 15.0
FREE = [R] * 9


def terms(**kw):
    base = dict(outcome=None, d_last=50.0, d_now=50.0, alpha=math.pi / 2, lidar=FREE, lidar_range=R,
                forward_ray=4, speed=1.0)
    base.update(kw)
    return reward_terms(P, **base)


def test_terms_are_the_six_by_name():
    t = terms()
    assert tuple(t) == REWARD_TERMS
    assert all(type(v) is float for v in t.values())
    assert t == {"terminal": 0.0, "distance": 0.0, "angle": 0.0, "obstacle": 0.0, "line": 0.2 * (15 - 10) / 10,
                 "speed": 0.0}


@pytest.mark.parametrize("outcome, value", [("captured", 10.0), ("collision", -10.0), ("out_of_bounds", -10.0),
                                            ("timeout", 0.0), (None, 0.0)])
def test_terminal_eq10(outcome, value):
    assert terms(outcome=outcome)["terminal"] == value


def test_distance_eq11():
    assert terms(d_last=40.0, d_now=38.5)["distance"] == pytest.approx(0.05 * 1.5)
    assert terms(d_last=40.0, d_now=41.0)["distance"] == pytest.approx(-0.05)


@pytest.mark.parametrize("alpha", [0.0, 0.3, -0.3, math.pi / 2, -2.0, math.pi, -math.pi])
def test_angle_eq12_uses_the_magnitude_of_alpha(alpha):
    assert terms(alpha=alpha)["angle"] == pytest.approx(0.2 / math.pi * (math.pi / 2 - abs(alpha)))


def test_obstacle_eq13_14():
    d = [R, R, 12.0, 9.0, R, R, R, R, R]
    expected = -1.5 * ((1 / 12 - 1 / R) + (1 / 9 - 1 / R))
    assert -0.5 < expected < 0
    assert terms(lidar=d)["obstacle"] == pytest.approx(expected)
    assert terms(lidar=[R, R, 2.0, 1.0, R, R, R, R, R])["obstacle"] == -0.5  # clipped at -r_clip
    assert terms(lidar=[0.0] + [R] * 8)["obstacle"] == -0.5  # a ray reading 0
    assert terms(lidar=FREE)["obstacle"] == 0.0 and math.copysign(1, terms()["obstacle"]) == 1


def test_line_eq15_reads_ray_5():
    d = [R] * 9
    d[4] = 6.0
    assert terms(lidar=d)["line"] == pytest.approx(0.2 * (6 - 10) / 10)
    d[4], d[3] = R, 1.0
    assert terms(lidar=d)["line"] == pytest.approx(0.2 * 0.5)


def test_speed_eq16():
    assert terms(speed=0.2)["speed"] == pytest.approx(-0.2 * (0.5 - 0.2))
    assert terms(speed=0.0)["speed"] == pytest.approx(-0.1)
    assert terms(speed=0.5)["speed"] == 0.0
    assert terms(speed=1.7)["speed"] == 0.0


def test_constants_come_from_params():
    p = RewardParams(k_T=3.0, k_D=1.0, k_theta=0.4, k_obs=2.0, r_clip=9.0, k_line=0.7, d_thr=5.0, k_V=1.0, v_c=1.0)
    t = reward_terms(p, outcome="captured", d_last=10.0, d_now=8.0, alpha=0.0, lidar=[R] * 8 + [3.0],
                     lidar_range=R, forward_ray=4, speed=0.5)
    assert t["terminal"] == 3.0 and t["distance"] == 2.0
    assert t["angle"] == pytest.approx(0.4 / 2) and t["speed"] == -0.5
    assert t["obstacle"] == pytest.approx(-2.0 * (1 / 3 - 1 / R)) and t["line"] == pytest.approx(0.7 * (15 - 5) / 5)  # ray 5 reads 15


# ---------------------------------------------------------------------------- in the env

def env_with(obstacles=(), **kw):
    env = PursuitEnv("simple", obstacles=list(obstacles), **kw)
    env.reset(seed=0)
    return env


def test_env_reward_terms_in_a_hand_built_situation():
    # pursuer at (100, 100) heading +x at speed 1; obstacle ahead; evader up and to the right
    env = env_with([(112.0, 100.0, 3.0)])
    env.unwrapped.set_state(pursuer=(100.0, 100.0, 1.0, 0.0), evader=(130.0, 140.0, 0.0, 0.0))
    d_last = math.hypot(30, 40)
    _, r, term, trunc, info = env.step(np.array([0.0, -0.6], np.float32))  # slow to v = 0.7
    v = 1.0 + float(np.float32(-0.6)) * 0.5
    px = 100.0 + v
    d_now = math.hypot(130 - px, 40)
    alpha = math.atan2(40, 130 - px)
    d5 = 112.0 - 3.0 - px
    side = info["lidar"]  # the two rays next to ray 5 (+-40 deg) miss the r=3 obstacle 8 units ahead
    assert side[4] == pytest.approx(d5, abs=1e-9) and [d for i, d in enumerate(side) if i != 4] == [R] * 8
    t = info["reward_terms"]
    assert t["terminal"] == 0.0
    assert t["distance"] == pytest.approx(0.05 * (d_last - d_now))
    assert t["angle"] == pytest.approx(0.2 / math.pi * (math.pi / 2 - alpha))
    assert t["obstacle"] == pytest.approx(max(-1.5 * (1 / d5 - 1 / R), -0.5))
    assert t["line"] == pytest.approx(0.2 * (d5 - 10) / 10)
    assert t["speed"] == 0.0
    assert type(r) is float and r == pytest.approx(sum(t.values()))
    assert not term and not trunc


def test_env_reward_speed_and_negative_alpha():
    env = env_with()
    env.unwrapped.set_state(pursuer=(150.0, 150.0, 0.0, 0.0), evader=(150.0, 100.0, 0.0, 0.0))
    _, r, _, _, info = env.step(np.array([0.0, 0.4], np.float32))  # v = 0.2 < v_c
    v = float(np.float32(0.4)) * 0.5
    t = info["reward_terms"]
    assert t["speed"] == pytest.approx(-0.2 * (0.5 - v))
    alpha = math.atan2(-50, -v)  # evader below: clockwise of the heading, |alpha| > pi / 2
    assert t["angle"] == pytest.approx(0.2 / math.pi * (math.pi / 2 - abs(alpha)))
    assert t["angle"] < 0 and t["obstacle"] == 0.0 and t["line"] == pytest.approx(0.1)


def test_env_terminal_terms_per_outcome():
    env = env_with([(158.0, 150.0, 5.0)], capture_radius=5.0)
    env.unwrapped.set_state(pursuer=(152.0, 150.0, 2.0, 0.0), evader=(100.0, 100.0, 0.0, 0.0))
    _, r, term, _, info = env.step(np.zeros(2, np.float32))
    assert info["outcome"] == "collision" and info["reward_terms"]["terminal"] == -10.0
    assert info["reward_terms"]["obstacle"] == -0.5 and term

    env = env_with()
    env.unwrapped.set_state(pursuer=(150.0, 150.0, 2.0, 0.0), evader=(157.0, 150.0, 0.0, 0.0))
    _, r, term, _, info = env.step(np.zeros(2, np.float32))  # d_t = 5 = capture_radius
    assert info["outcome"] == "captured" and info["reward_terms"]["terminal"] == 10.0 and term

    env = env_with()
    env.unwrapped.set_state(pursuer=(299.0, 150.0, 2.0, 0.0), evader=(100.0, 100.0, 0.0, 0.0))
    _, r, term, _, info = env.step(np.zeros(2, np.float32))
    assert info["outcome"] == "out_of_bounds" and info["reward_terms"]["terminal"] == -10.0 and term
