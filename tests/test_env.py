"""PursuitEnv: spaces, outcomes and their precedence, determinism, noise, actions, env checkers."""
from __future__ import annotations

import math
import warnings

import gymnasium as gym
import numpy as np
import pytest

import uavsim
from uavsim.env import PursuitEnv
from uavsim.params import OUTCOMES, REWARD_TERMS

ZERO = np.zeros(2, np.float32)


def placed(obstacles=(), pursuer=(150.0, 150.0, 0.0, 0.0), evader=(40.0, 40.0, 0.0, 0.0), **kw):
    env = PursuitEnv("simple", obstacles=list(obstacles), **kw)
    env.reset(seed=0)
    env.set_state(pursuer=pursuer, evader=evader)
    return env


def run(env, actions, seed):
    obs, info = env.reset(seed=seed)
    out = [(obs, None, info)]
    for a in actions:
        obs, r, term, trunc, info = env.step(a)
        out.append((obs, r, info))
        if term or trunc:
            break
    return out


# ---------------------------------------------------------------------------- spaces and info

def test_spaces_and_metadata():
    env = PursuitEnv()
    assert env.metadata == {"render_modes": ["human", "rgb_array"], "render_fps": 30}
    assert env.action_space == gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
    box = env.observation_space
    assert box.shape == (20,) and box.dtype == np.float32
    lo = [0, 0, -1, 0, 0, 0, -1, 0] + [0] * 9 + [-1, 0, -1]
    hi = [1, 1, 1, 1, 1, 1, 1, np.float32(math.sqrt(2) / 2)] + [1] * 9 + [1, 1, 1]
    assert box.low.tolist() == lo and box.high.tolist() == pytest.approx(hi)
    assert env.unwrapped.obstacles.shape == (7, 3) and env.unwrapped.scenario.name == "simple"
    for key in ("Action Space", "Observation Space", "Rewards", "Episode End", "Arguments"):
        assert f"## {key}" in PursuitEnv.__doc__


def test_registered_and_makeable_with_overrides():
    env = gym.make(uavsim.ENV_ID, scenario="complex", capture_radius=3.0, noise=True)
    assert env.unwrapped.scenario.episode.capture_radius == 3.0 and env.unwrapped.scenario.lidar.noise
    assert env.unwrapped.obstacles.shape == (20, 3)


def test_observation_by_hand():
    env = placed(pursuer=(60.0, 90.0, 1.5, 0.5), evader=(100.0, 60.0, -0.6, 0.8))
    obs, _, _, _, info = env.step(ZERO)
    x, y, v, th = info["pursuer"]
    ex, ey, evx, evy = info["evader"]
    beta = math.atan2(ey - y, ex - x)
    alpha = (beta - th + math.pi) % (2 * math.pi) - math.pi
    expected = [x / 300, y / 300, th / math.pi - 1, v / 2, ex / 300, ey / 300,
                (math.atan2(evy, evx) % (2 * math.pi)) / math.pi - 1, math.hypot(evx, evy) / 2,
                *(np.asarray(info["lidar"]) / 15), beta / math.pi, math.hypot(ex - x, ey - y) / math.hypot(300, 300),
                alpha / math.pi]
    np.testing.assert_allclose(obs, np.array(expected, np.float32), rtol=0, atol=1e-7)
    assert alpha < 0  # evader clockwise of the heading (down-right of a heading of 0.5 rad)


def test_info_keys_after_reset_and_step():
    env = PursuitEnv()
    obs, info = env.reset(seed=1)
    assert set(info) == {"pursuer", "evader", "lidar", "outcome"} and info["outcome"] is None
    assert len(info["pursuer"]) == 4 and len(info["evader"]) == 4 and info["lidar"].shape == (9,)
    assert info["pursuer"][2] == 0.0 and 0 <= info["pursuer"][3] < 2 * math.pi
    obs, r, term, trunc, info = env.step(ZERO)
    assert set(info) == {"pursuer", "evader", "lidar", "outcome", "reward_terms"}
    assert tuple(info["reward_terms"]) == REWARD_TERMS
    assert type(r) is float and type(term) is bool and type(trunc) is bool


def test_returns_fresh_arrays_each_call():
    env = PursuitEnv()
    o1, i1 = env.reset(seed=0)
    o2, _, _, _, i2 = env.step(ZERO)
    o3, _, _, _, i3 = env.step(ZERO)
    assert not np.shares_memory(o2, o3) and not np.shares_memory(i2["lidar"], i3["lidar"])
    assert not np.shares_memory(o1, o2)
    snap = env.snapshot()
    assert snap.pursuer_trail.shape == (3, 2) and snap.evader_trail.shape == (3, 2)
    assert snap.step == 2 and snap.obstacles.shape == (7, 3) and snap.lidar_angles.shape == (9,)
    assert tuple(snap.pursuer_trail[-1]) == i3["pursuer"][:2]


# ---------------------------------------------------------------------------- outcomes

def step_once(env, action=ZERO):
    return env.step(action)


def test_capture():
    env = placed(pursuer=(150.0, 150.0, 1.0, 0.0), evader=(155.5, 150.0, 0.0, 0.0))
    _, r, term, trunc, info = step_once(env)
    assert (info["outcome"], term, trunc, info["is_success"]) == ("captured", True, False, True)


def test_collision_at_the_end_point():
    env = placed([(155.0, 150.0, 3.0)], pursuer=(150.0, 150.0, 1.5, 0.0))
    _, r, term, trunc, info = step_once(env)
    assert (info["outcome"], term, trunc, info["is_success"]) == ("collision", True, False, False)


def test_collision_by_a_tunnelling_step_whose_end_point_is_clear():
    # a thin obstacle 1.1 beside the middle of a 2-unit step: both end disks are clear
    # (distance sqrt(1 + 1.21) > 1 + 0.2) but the swept capsule touches it (1.1 < 1.2)
    obstacle = (150.0, 151.1, 0.2)
    env = placed([obstacle], pursuer=(149.0, 150.0, 2.0, 0.0))
    u = env.unwrapped
    assert u._world.step() is False  # start clear (both bodies at rest after set_state)
    u._pursuer.place(151.0, 150.0, 2.0, 0.0)
    assert u._world.step() is False  # end point clear: no Pymunk contact there
    env.set_state(pursuer=(149.0, 150.0, 2.0, 0.0))
    _, r, term, _, info = step_once(env)
    assert info["pursuer"][:2] == (151.0, 150.0)
    assert (info["outcome"], term, info["reward_terms"]["terminal"]) == ("collision", True, -10.0)
    # and a path 1.25 beside it is no collision
    env = placed([(150.0, 151.25, 0.2)], pursuer=(149.0, 150.0, 2.0, 0.0))
    assert step_once(env)[4]["outcome"] is None


def test_fast_straight_crossing_of_a_small_obstacle_is_a_collision():
    env = placed([(150.0, 150.0, 0.3)], pursuer=(148.5, 150.0, 1.5, 0.0))
    env.step(np.array([0.0, 1.0], np.float32))  # v = 2: 148.5 -> 150.5 straight through
    assert env.unwrapped._outcome == "collision"


def test_out_of_bounds_and_clipped_terminal_observation():
    env = placed(pursuer=(299.5, 150.0, 2.0, 0.0))
    obs, r, term, trunc, info = step_once(env)
    assert (info["outcome"], term, trunc, info["is_success"]) == ("out_of_bounds", True, False, False)
    assert info["pursuer"][0] == 301.5
    assert env.observation_space.contains(obs) and obs[0] == 1.0


def test_timeout_is_truncated_not_terminated():
    env = placed(pursuer=(150.0, 150.0, 0.0, 0.0), evader=(40.0, 40.0, 0.0, 0.0), max_steps=6)
    for k in range(1, 7):
        _, r, term, trunc, info = env.step(ZERO)
        assert term is False and trunc is (k == 6)
        assert info["outcome"] == ("timeout" if k == 6 else None)
    assert info["is_success"] is False and info["reward_terms"]["terminal"] == 0.0


def test_capture_on_the_last_step_is_terminated_not_truncated():
    env = placed(pursuer=(150.0, 150.0, 1.0, 0.0), evader=(160.0, 150.0, 0.0, 0.0), max_steps=3)
    steps = [env.step(np.array([0.0, 1.0], np.float32)) for _ in range(3)]  # 151.5, 153.5, 155.5
    assert [s[4]["outcome"] for s in steps] == [None, None, "captured"]
    assert steps[-1][2] is True and steps[-1][3] is False and steps[-1][4]["is_success"] is True


def test_collision_beats_capture():
    env = placed([(152.0, 147.5, 1.6)], pursuer=(150.0, 150.0, 2.0, 0.0), evader=(154.0, 150.0, 0.0, 0.0))
    _, r, term, _, info = step_once(env)  # ends at (152, 150): d_t = 2 and 2.5 < 1 + 1.6 from the centre
    assert info["outcome"] == "collision" and info["is_success"] is False
    assert info["reward_terms"]["terminal"] == -10.0 and term


def test_out_of_bounds_beats_capture():
    env = placed(pursuer=(299.0, 150.0, 2.0, 0.0), evader=(297.0, 152.0, 0.0, 0.0))
    _, r, term, _, info = step_once(env)
    assert math.hypot(301.0 - 297.0, 2.0) <= 5.0
    assert info["outcome"] == "out_of_bounds" and info["is_success"] is False and term


def test_collision_beats_out_of_bounds():
    # the step 298.5 -> 300.5 grazes a small obstacle at the edge on its way out
    env = placed([(299.3, 151.3, 0.5)], pursuer=(298.5, 150.0, 2.0, 0.0))
    _, r, term, _, info = step_once(env)
    assert info["pursuer"][0] == 300.5 and info["outcome"] == "collision" and term


def test_outcomes_seen_in_random_play_are_the_four():
    env = PursuitEnv("simple", max_steps=150)
    env.reset(seed=11)
    rng = np.random.default_rng(0)
    seen = set()
    for _ in range(80):
        while True:
            _, r, term, trunc, info = env.step(rng.uniform(-1, 1, 2).astype(np.float32))
            if term or trunc:
                seen.add(info["outcome"])
                assert "is_success" in info
                env.reset()
                break
            assert "is_success" not in info and info["outcome"] is None
    assert seen <= set(OUTCOMES) and {"collision", "out_of_bounds", "timeout"} <= seen


# ---------------------------------------------------------------------------- actions

def test_out_of_range_actions_are_clipped():
    a = placed(pursuer=(150.0, 150.0, 1.0, 0.0))
    b = placed(pursuer=(150.0, 150.0, 1.0, 0.0))
    ra = a.step(np.array([7.0, -3.0], np.float32))
    rb = b.step(np.array([1.0, -1.0], np.float32))
    assert np.array_equal(ra[0], rb[0]) and ra[1] == rb[1] and ra[4]["pursuer"] == rb[4]["pursuer"]
    assert ra[4]["pursuer"][2] == 0.5  # 1 - 1 * dv_max
    assert a.step([0.5, 2.0])[4]["pursuer"][2] == 1.0  # a list works too; lambda_v 2 acts as 1


@pytest.mark.parametrize("bad", [np.array([np.nan, 0.0]), np.array([0.0, np.inf]), np.array([-np.inf, 1.0]),
                                 np.zeros(3), np.zeros((1, 2)), np.zeros(()), "up", [1.0, "x"]])
def test_invalid_actions_raise_value_error_naming_the_action(bad):
    env = PursuitEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action") as exc:
        env.step(bad)
    assert repr(bad)[:8] in str(exc.value) or str(bad)[:3] in str(exc.value)


# ---------------------------------------------------------------------------- determinism and noise

def test_same_seed_and_actions_give_identical_episodes():
    actions = np.random.default_rng(3).uniform(-1, 1, (300, 2)).astype(np.float32)
    for scenario in ("simple", "complex"):
        a = run(PursuitEnv(scenario), actions, seed=17)
        b = run(PursuitEnv(scenario), actions, seed=17)
        assert len(a) == len(b)
        for (oa, ra, ia), (ob, rb, ib) in zip(a, b):
            assert np.array_equal(oa, ob) and ra == rb
            assert ia["pursuer"] == ib["pursuer"] and ia["evader"] == ib["evader"]
            assert np.array_equal(ia["lidar"], ib["lidar"]) and ia.get("reward_terms") == ib.get("reward_terms")
    c = run(PursuitEnv("simple"), actions, seed=18)
    assert not np.array_equal(a[0][0], c[0][0])


def test_per_episode_generator_is_deterministic_and_redraws():
    gen = {"count": 25, "radius_min": 3.0, "radius_max": 9.0, "per_episode": True}
    env = PursuitEnv("simple", generator=gen)
    env.reset(seed=4)
    first = env.obstacles.copy()
    env.reset()
    assert env.obstacles.shape == (25, 3) and not np.array_equal(first, env.obstacles)
    env.reset(seed=4)
    assert np.array_equal(first, env.obstacles)


def test_noise_changes_only_the_observed_rays():
    actions = np.random.default_rng(8).uniform(-1, 1, (400, 2)).astype(np.float32)
    clean = run(PursuitEnv("complex"), actions, seed=5)
    noisy = run(PursuitEnv("complex", noise=True), actions, seed=5)
    assert len(clean) == len(noisy)
    differs = False
    for (oc, rc, ic), (on, rn, in_) in zip(clean, noisy):
        assert rc == rn and ic["pursuer"] == in_["pursuer"] and ic["evader"] == in_["evader"]
        assert np.array_equal(ic["lidar"], in_["lidar"]) and ic["outcome"] == in_["outcome"]
        assert np.array_equal(np.delete(oc, range(8, 17)), np.delete(on, range(8, 17)))
        assert on[8:17].min() >= 0 and on[8:17].max() <= 1
        differs |= not np.array_equal(oc[8:17], on[8:17])
        noise = on[8:17] - oc[8:17]
        inner = (oc[8:17] > 0.3) & (oc[8:17] < 0.7)
        assert np.all(np.abs(noise[inner]) < 0.05 * 6)
    assert differs


def test_noise_sigma_is_0_05():
    env = PursuitEnv("simple", obstacles=[], noise=True, noise_sigma=0.05)
    env.reset(seed=0)
    env.set_state(pursuer=(150.0, 150.0, 0.0, 0.0))
    rays = np.concatenate([env.step(ZERO)[0][8:17] for _ in range(300)])
    # every true ray reads 1: the noisy ones are min(1, 1 + z), z ~ N(0, sigma); the half below 1
    # is 1 - |z|, whose root mean square deviation estimates sigma
    below = 1.0 - rays[rays < 1.0].astype(np.float64)
    assert rays.max() == 1.0 and 0.4 < len(below) / len(rays) < 0.6
    assert 0.045 < math.sqrt(np.mean(below**2)) < 0.055


# ---------------------------------------------------------------------------- env checkers

def test_gymnasium_check_env_is_clean_including_render_modes(monkeypatch):
    from gymnasium.utils.env_checker import check_env

    pytest.importorskip("uavsim.render")
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")  # check_env also renders in "human" mode
    env = gym.make(uavsim.ENV_ID, scenario="simple", render_mode="rgb_array")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
        env.reset(seed=0)
        frame = env.render()
    env.close()
    assert not caught, [str(w.message) for w in caught]
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3


def test_stable_baselines3_check_env_is_clean():
    sb3_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sb3_checker.check_env(PursuitEnv("simple"), warn=True)
    assert not caught, [str(w.message) for w in caught]


@pytest.mark.parametrize("scenario", ["complex", "generated-1000"])
def test_collision_outcome_matches_an_analytic_swept_check_along_random_runs(scenario):
    """Collision iff the capsule of pursuer radius around the step's segment meets an obstacle."""
    env = PursuitEnv(scenario)
    env.reset(seed=9)
    rng = np.random.default_rng(2)
    collisions = 0
    for _ in range(1500):
        x0, y0 = env.unwrapped._pursuer.x, env.unwrapped._pursuer.y
        _, _, term, trunc, info = env.step(rng.uniform(-1, 1, 2).astype(np.float32))
        x1, y1 = info["pursuer"][:2]
        obs = env.unwrapped.obstacles
        sx, sy = x1 - x0, y1 - y0
        ss = sx * sx + sy * sy
        t = np.clip(((obs[:, 0] - x0) * sx + (obs[:, 1] - y0) * sy) / ss, 0, 1) if ss > 0 else np.zeros(len(obs))
        gap = np.hypot(x0 + t * sx - obs[:, 0], y0 + t * sy - obs[:, 1]) - obs[:, 2] - 1.0
        assert (info["outcome"] == "collision") == bool(gap.min() < 0), (info, gap.min())
        collisions += info["outcome"] == "collision"
        if term or trunc:
            env.reset()
    assert collisions >= 5


def test_observation_stays_in_the_box_with_a_fast_fixed_evader():
    env = PursuitEnv("simple", evader_spawn={"x": 200.0, "y": 200.0, "vx": 3.0, "vy": 0.0})
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)


def test_the_env_never_imports_torch():
    """``import uavsim`` and a full episode of the registered env leave torch unimported."""
    import subprocess
    import sys

    code = (
        "import sys, numpy as np, gymnasium as gym, uavsim\n"
        "env = gym.make(uavsim.ENV_ID, scenario='complex', noise=True)\n"
        "env.reset(seed=0)\n"
        "rng = np.random.default_rng(0)\n"
        "done = False\n"
        "while not done:\n"
        "    _, _, term, trunc, _ = env.step(rng.uniform(-1, 1, 2).astype(np.float32))\n"
        "    done = term or trunc\n"
        "env.close()\n"
        "bad = sorted(m for m in sys.modules if m == 'torch' or m.startswith(('torch.', 'agents')))\n"
        "print(bad)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]", out


# ---------------------------------------------------------------------------- misuse is refused

def test_step_before_reset_raises_for_the_raw_env_and_through_gym_make():
    from gymnasium.error import ResetNeeded

    for env in (PursuitEnv("simple"), PursuitEnv("simple", generator={"count": 20, "radius_min": 2, "radius_max": 5, "per_episode": True})):
        with pytest.raises(ResetNeeded, match="before reset"):
            env.step(ZERO)
    with pytest.raises(ResetNeeded):
        gym.make(uavsim.ENV_ID).step(ZERO)


@pytest.mark.parametrize("how", ["terminated", "truncated"])
def test_step_after_the_episode_ended_raises_until_reset(how):
    from gymnasium.error import ResetNeeded

    if how == "terminated":
        env = placed(pursuer=(150.0, 150.0, 1.0, 0.0), evader=(155.5, 150.0, 0.0, 0.0))
    else:
        env = placed(max_steps=1)
    _, _, term, trunc, info = env.step(ZERO)
    assert (term, trunc) == ((True, False) if how == "terminated" else (False, True))
    for _ in range(2):
        with pytest.raises(ResetNeeded, match=f"after the episode ended \\(outcome '{info['outcome']}'\\)"):
            env.step(ZERO)
    assert env._steps == 1  # the refused steps changed nothing
    env.reset(seed=1)
    env.step(ZERO)


def test_unknown_reset_options_raise_naming_them():
    env = PursuitEnv("simple")
    with pytest.raises(ValueError, match=r"unknown option\(s\) 'bogus', 'seed2'"):
        env.reset(seed=0, options={"seed2": 1, "bogus": True})
    env.reset(seed=0, options={})
    env.reset(seed=0, options=None)


@pytest.mark.parametrize("size", [0, -600, 2.5, "wide", True, None])
def test_bad_render_size_is_refused_at_construction(size):
    with pytest.raises(ValueError, match="render_size must be a positive whole number"):
        PursuitEnv("simple", render_mode="rgb_array", render_size=size)


def test_whole_float_render_size_is_accepted():
    assert PursuitEnv("simple", render_size=320.0).render_size == 320


def test_a_non_finite_reward_raises_naming_the_constants():
    import dataclasses

    from uavsim.scenario import ScenarioError

    env = placed(pursuer=(150.0, 150.0, 1.0, 0.0))
    env._rp = dataclasses.replace(env._rp, k_V=1e308, v_c=1e308)  # constants the loader may bound
    with pytest.raises(ScenarioError, match=r"reward: the reward is not finite at step 1: term\(s\) speed = -inf "
                                            r"overflow with reward.k_V = 1e\+308, reward.v_c = 1e\+308"):
        env.step(ZERO)


def test_a_non_finite_observation_raises_instead_of_returning_nan():
    from uavsim.scenario import ScenarioError

    env = placed(pursuer=(150.0, 150.0, 1.0, math.nan))  # what an overflowing constant leads to
    with pytest.raises(ScenarioError, match="the state left floating-point range at step 1"):
        env.step(ZERO)
