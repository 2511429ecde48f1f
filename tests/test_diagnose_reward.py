"""research.diagnose and research.diagnose_replay (behind tools/diagnose_reward.py): the pieces its
measurement rests on, each against an expectation worked out independently (by hand, in closed form,
or by the env's own evaluation loop)."""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

import uavsim  # noqa: F401  (registers the env)
from research import diagnose as dr
from research import diagnose_replay as replay
from agents.rollout import batch_policy
from uavsim.app.evaluation.batched import evaluate_sequential
from uavsim.env import PursuitEnv
from uavsim.policies import pure_pursuit
from uavsim.scenario import load_scenario

ROOT = Path(__file__).resolve().parent.parent


def _steer_policy(obs: np.ndarray) -> np.ndarray:
    """A cheap deterministic obs -> action policy (no torch): turn a third of the way towards the
    evader at 60 % throttle. Slow enough to give episodes of a few hundred steps."""
    return np.array([np.clip(obs[19] * math.pi / (math.pi / 6) / 3, -1, 1), 0.2], dtype=np.float32)


def _empty_env(pursuer_spawn, evader_spawn, **overrides) -> PursuitEnv:
    return PursuitEnv("simple", obstacles=[], pursuer_spawn=pursuer_spawn, evader_spawn=evader_spawn, **overrides)


# ----------------------------------------------------------------------------- returns
def test_discounted_return_by_hand():
    # 1 + 0.5*2 + 0.25*3 = 2.75; bootstrap: + 0.5^3 * 4 = 0.5
    assert replay.discounted_return([1.0, 2.0, 3.0], 0.5) == pytest.approx(2.75, abs=1e-12)
    assert replay.discounted_return([1.0, 2.0, 3.0], 0.5, bootstrap=4.0) == pytest.approx(3.25, abs=1e-12)
    assert replay.discounted_return([], 0.9, bootstrap=2.0) == pytest.approx(2.0)
    # the README's capture estimate: 20 steps of 0.25 then k_T = 10 at gamma 0.99 (docs/RESULTS.md)
    g = replay.discounted_return([0.25] * 20, 0.99) + 0.99 ** 20 * 10
    assert g == pytest.approx(0.25 * (1 - 0.99 ** 20) / 0.01 + 10 * 0.99 ** 20, abs=1e-9)


def test_k_T_rescaling_of_the_terminal_term_by_hand():
    # three steps of shaping 0.1, 0.2, 0.3 and a capture bonus of 10 on the last step
    rewards = [0.1, 0.2, 10.3]
    terminal = [0.0, 0.0, 10.0]
    scaled = replay.rescale_terminal(rewards, terminal, 30.0 / 10.0)
    np.testing.assert_allclose(scaled, [0.1, 0.2, 30.3], atol=1e-12)
    # G at k_T = 30 with gamma 0.9: 0.1 + 0.9*0.2 + 0.81*30.3 = 24.823
    assert replay.discounted_return(scaled, 0.9) == pytest.approx(24.823, abs=1e-9)
    # a collision's -k_T scales the same way; factor 1 changes nothing
    np.testing.assert_allclose(replay.rescale_terminal([-9.8], [-10.0], 2.0), [-19.8], atol=1e-12)
    np.testing.assert_array_equal(replay.rescale_terminal(rewards, terminal, 1.0), rewards)


def test_branch_returns_bootstrap_only_on_timeout():
    ep = replay.Episode(index=0, rng={}, outcome="timeout", obs=[np.zeros(20)] * 3, rewards=[1.0, 1.0],
                    terms=[{"terminal": 0.0}, {"terminal": 0.0}], actions=[np.zeros(2)] * 2)
    out = dr.branch_returns(ep, 0.5, lambda o: np.zeros(2), lambda o, a: 8.0, [1.0, 3.0])
    assert out["G"] == pytest.approx(1 + 0.5 + 0.25 * 8)  # truncated: bootstrapped with minQ = 8
    assert out["G_by_k_T"] == pytest.approx([3.5, 3.5])  # no terminal term to rescale
    ep.outcome, ep.terms = "captured", [{"terminal": 0.0}, {"terminal": 1.0}]
    out = dr.branch_returns(ep, 0.5, lambda o: np.zeros(2), lambda o, a: 8.0, [1.0, 3.0])
    assert out["G"] == pytest.approx(1.5) and out["bootstrap_q"] is None  # terminated: no bootstrap
    assert out["G_by_k_T"] == pytest.approx([1.5, 1 + 0.5 * 3])


# ----------------------------------------------------------------------------- the chase controller
def _chase(pursuer, evader):
    """The diagnosis' chaser (uavsim.policies.pure_pursuit) at the default dtheta_max = pi / 6."""
    return pure_pursuit(load_scenario("simple")).from_state(pursuer, evader)


def test_pure_pursuit_action():
    # evader straight ahead: no turn, full throttle
    np.testing.assert_allclose(_chase((0, 0, 1, 0.0), (10, 0, 0, 0)), [0.0, 1.0])
    # evader 15 degrees to the left: half a maximal turn, counter-clockwise
    a = _chase((0, 0, 1, 0.0), (math.cos(math.radians(15)), math.sin(math.radians(15)), 0, 0))
    np.testing.assert_allclose(a, [0.5, 1.0], atol=1e-6)
    # evader to the right, far beyond one step's turn: saturates at -1 (heading wraps around 2 pi)
    np.testing.assert_allclose(_chase((0, 0, 1, 0.1), (0, -10, 0, 0)), [-1.0, 1.0])


def _covered(k: int) -> float:
    """Eq. 7 from rest at lambda_v = +1: speed after step j is min(0.5 j, 2), so the distance
    flown in k steps is 0.5 + 1 + 1.5 + 2 (k - 3) = 2k - 3 for k >= 4."""
    return 2.0 * k - 3.0 if k >= 4 else 0.25 * k * (k + 1)


@pytest.mark.parametrize("evader_vx, expected", [
    # stationary evader 50.5 ahead: capture when 2k - 3 >= 50.5 - 5, i.e. k = 25 (gap 5.5 at k = 24)
    (0.0, 25),
    # evader receding along the line of sight at 1/step: 50.5 + k - (2k - 3) <= 5, i.e. k = 49
    (1.0, 49),
])
def test_pure_pursuit_capture_time_matches_the_closed_form(evader_vx, expected):
    env = _empty_env({"x": 50.0, "y": 150.0, "heading": 0.0}, {"x": 100.5, "y": 150.0, "vx": evader_vx, "vy": 0.0})
    assert env.scenario.pursuer.dv_max == 0.5 and env.scenario.pursuer.v_max == 2.0
    assert env.scenario.episode.capture_radius == 5.0
    obs, info = env.reset(seed=0)
    ep = replay.run_episode(env, lambda _o, i: _chase(i["pursuer"], i["evader"]), obs, info)
    assert ep.outcome == "captured"
    assert ep.steps == expected
    gap_before = 50.5 + evader_vx * (expected - 1) - _covered(expected - 1)
    assert gap_before > 5.0  # the closed form agrees that the step before was not yet a capture
    assert ep.pursuer[-1][2] == 2.0  # at full speed by then


# ----------------------------------------------------------------------------- env assumptions
def test_evader_trajectory_does_not_depend_on_the_pursuer():
    """Eq. 8, 9 (docs/MODEL.md): the evader reacts to walls and obstacles only, and its redraws come from
    np_random whatever the pursuer does. Two very different pursuers, same seed, on the complex
    map (many Eq. 9 redraws): the evader's states must agree for as long as both episodes last."""
    runs = []
    for controller in (lambda _o, _i: np.array([0.0, -1.0]),  # sits still at its spawn
                       lambda _o, _i: np.array([1.0, -0.5]) if _i["pursuer"][2] > 0.5 else np.array([1.0, 1.0])):
        env = PursuitEnv("complex")
        obs, info = env.reset(seed=7)
        runs.append(replay.run_episode(env, controller, obs, info, max_steps=300))
    a, b = runs
    n = min(len(a.evader), len(b.evader))
    assert n > 200, "the comparison must cover a long stretch"
    assert not np.allclose(np.array(a.pursuer[:n])[:, :2], np.array(b.pursuer[:n])[:, :2])  # pursuers differ
    velocities = {tuple(np.round(e[2:], 9)) for e in a.evader[:n]}
    assert len(velocities) > 2, "the evader should have turned (walls or Eq. 9) in this stretch"
    np.testing.assert_array_equal(np.array(a.evader[:n]), np.array(b.evader[:n]))


def test_evaluation_pass_matches_evaluate_sequential_episode_for_episode_counts():
    """Episode i of the tool is episode i of `uavsim evaluate`: same seeding, same outcomes/steps."""
    env = PursuitEnv("simple", max_steps=120)
    counts, kept = replay.evaluate(env, _steer_policy, episodes=6, seed=12345, keep=lambda ep: True)
    result = evaluate_sequential(batch_policy(_steer_policy), PursuitEnv("simple", max_steps=120), episodes=6,
                                 seed=12345)
    assert counts == result.outcomes
    assert sum(ep.steps for ep in kept) / 6 == pytest.approx(result.mean_steps)
    assert sum(sum(ep.rewards) for ep in kept) / 6 == pytest.approx(result.mean_return)


def test_replay_to_the_branch_step_is_bit_exact():
    env = PursuitEnv("simple", max_steps=120)
    _, kept = replay.evaluate(env, _steer_policy, episodes=4, seed=12345, keep=lambda ep: ep.steps > 60)
    assert len(kept) >= 2 and kept[0].index != kept[-1].index
    for ep in kept[::-1]:  # out of order: each replay must stand on its saved RNG state alone
        obs, info = replay.replay_to(env, ep, 60)
        np.testing.assert_array_equal(obs, ep.obs[60])
        assert info["pursuer"] == ep.pursuer[60] and info["evader"] == ep.evader[60]
        assert info["lidar"].tolist() == ep.lidar[60].tolist()
    # and the check can fail: one action nudged by 1e-4 is noticed
    ep = kept[0]
    ep.actions[10] = ep.actions[10] + np.float32(1e-4)
    with pytest.raises(replay.ReplayMismatch):
        replay.replay_to(env, ep, 60)


# ----------------------------------------------------------------------------- exits geometry
def test_exit_geometry_by_hand():
    obstacles = np.array([[10.0, 10.0, 3.0], [50.0, 0.0, 5.0]])
    assert replay.nearest_obstacle_surface(14.0, 13.0, obstacles) == pytest.approx(2.0)  # |(4, 3)| - 3
    assert replay.nearest_obstacle_surface(0.0, 0.0, np.zeros((0, 3))) == math.inf
    assert replay.nearest_obstacle(52.0, 8.0, obstacles)[1] == 1
    assert replay.wall_gap((278.0, 110.0, 12.0), 300, 300) == pytest.approx(10.0)  # complex.json's right-edge circle
    # just beyond the left edge, heading 30 degrees off the outward normal -x: 60 degrees to the wall
    assert replay.crossing_angle_deg(-0.5, 150.0, math.pi + math.radians(30), 300, 300) == pytest.approx(60.0)
    # beyond the top edge heading almost along it (+x, 3 degrees up): 3 degrees
    assert replay.crossing_angle_deg(100.0, 300.2, math.radians(3), 300, 300) == pytest.approx(3.0)
    assert replay.crossing_angle_deg(100.0, 100.0, 0.0, 300, 300) is None


# ----------------------------------------------------------------------------- end to end

def _tiny_checkpoint(tmp_path, base: str, max_steps: int, ckpt):
    """An untrained 8-8 MPTD3 checkpoint for a bundled map cut to ``max_steps`` (saved as tiny.json)."""
    import agents

    scenario = json.loads((ROOT / "scenarios" / f"{base}.json").read_text())
    scenario.pop("$schema", None)
    scenario["episode"] = {"max_steps": max_steps}
    path = tmp_path / "tiny.json"
    path.write_text(json.dumps(scenario))
    env = PursuitEnv(str(path))
    agent = agents.MPTD3(env.observation_space, env.action_space, agents.MPTD3Config(hidden_sizes=(8, 8)), seed=2)
    agents.save_checkpoint(ckpt, agent, run={"scenario": str(path), "noise": False}, save_replay=False)
    return ckpt


def test_cli_end_to_end_on_a_tiny_checkpoint(tmp_path, one_torch_thread, capsys):
    ckpt = _tiny_checkpoint(tmp_path, "complex", 40, tmp_path / "checkpoint.pt")
    out = tmp_path / "out" / "diag.json"
    rc = dr.main([str(ckpt), "--episodes", "12", "--branch-step", "20", "--exits", "--out", str(out), "--no-progress"])
    assert rc == 0
    report = json.loads(out.read_text())
    assert not list(out.parent.glob(".*tmp"))  # atomic write left nothing behind
    assert sum(report["outcomes"].values()) == 12
    assert report["outcomes"]["timeout"] >= 1 and report["outcomes"]["out_of_bounds"] >= 1  # both parts exercised
    assert report["branches"]["states"] == report["outcomes"]["timeout"] == len(report["states"])
    assert report["exits"]["summary"]["exits"] == report["outcomes"]["out_of_bounds"]
    assert report["branches"]["chase_evader_max_deviation"] == 0.0
    for rec in report["states"]:
        assert rec["follow"]["outcome"] == "timeout" and rec["follow"]["steps"] == 20
        assert len(rec["chase"]["G_by_k_T"]) == 3
        assert rec["chase"]["G_by_k_T"][0] == pytest.approx(rec["chase"]["G"])  # k_T = 10: unchanged
    assert "G_follow" in capsys.readouterr().out
    assert dr.main([str(ckpt), "--episodes", "2", "--branch-step", "40", "--out", str(out), "--no-progress"]) == 2


def test_default_names_differ_when_the_settings_differ(tmp_path, one_torch_thread, monkeypatch):
    """Two diagnoses of one checkpoint with other budgets keep both files (neither replaces the other)."""
    from uavsim.app import envs
    from research.diagnose import diagnose_checkpoint

    ckpt = _tiny_checkpoint(tmp_path, "simple", 30, tmp_path / "run" / "checkpoint.pt")
    monkeypatch.setattr(envs, "RESULTS_DIR", tmp_path / "results")
    _, a = diagnose_checkpoint(ckpt, episodes=2, branch_step=10, progress=False)
    _, b = diagnose_checkpoint(ckpt, episodes=3, branch_step=10, progress=False)
    _, c = diagnose_checkpoint(ckpt, episodes=2, branch_step=10, progress=False)
    assert a != b and a == c and a.exists() and b.exists()
    assert a.name.startswith("diagnose-run-tiny-s12345-n2-")
