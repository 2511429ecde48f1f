"""agents.rollout: the one episode runner (hooks, stop, replay-and-branch), torch-free."""
import subprocess
import sys

import gymnasium as gym
import numpy as np

from agents.rollout import ActionReplay, env_rng_state, run_episode, run_episodes, set_env_rng_state


def _env():
    return gym.make("Pendulum-v1", max_episode_steps=20)


def test_runs_to_truncation_and_counts():
    env = _env()
    ep = run_episode(env, lambda o: np.zeros(1, np.float32), seed=3)
    assert ep.done and ep.truncated and not ep.terminated and ep.timeout
    assert ep.steps == 20 and ep.outcome == "timeout" and not ep.success
    assert np.isfinite(ep.episode_return)


def test_hooks_see_every_step_in_order_and_match_a_plain_loop():
    env = _env()
    seen, resets = [], []
    ep = run_episode(env, lambda o: -o[:1], seed=5, on_reset=lambda o, i: resets.append(o),
                     on_step=lambda t: seen.append((t.index, t.obs.copy(), t.reward, t.next_obs.copy())), keep=True)
    assert len(resets) == 1 and [s[0] for s in seen] == list(range(20))
    obs, _ = env.reset(seed=5)
    total = 0.0
    for k in range(20):
        nxt, r, *_ = env.step(-obs[:1])
        assert np.array_equal(seen[k][1], obs) and seen[k][2] == r and np.array_equal(seen[k][3], nxt)
        total += float(r)
        obs = nxt
    assert total == ep.episode_return and len(ep.actions) == 20


def test_stop_and_max_steps_cut_the_episode_short():
    env = _env()
    n = []
    ep = run_episode(env, lambda o: np.zeros(1), seed=0, stop=lambda: len(n) >= 7, on_step=n.append)
    assert ep.steps == 7 and not ep.done and ep.outcome == "running"
    ep = run_episode(env, lambda o: np.zeros(1), seed=0, max_steps=4)
    assert ep.steps == 4 and not ep.done


def test_replay_to_step_k_then_branch_reproduces_the_recorded_episode():
    env = _env()
    rng = np.random.default_rng(1)
    policy = lambda o: rng.uniform(-2, 2, 1).astype(np.float32)  # noqa: E731
    state = None

    def save(i):
        nonlocal state
        state = env_rng_state(env) if i else None

    ep = next(run_episodes(env, policy, 1, seed=11, keep=True))
    set_env_rng_state(env, env_rng_state(env))  # a round trip keeps the generator usable
    env.reset(seed=11)
    head = run_episode(env, ActionReplay(ep.actions[:8]), seed=11, max_steps=8)
    assert np.array_equal(head.obs, ep.transitions[7].next_obs)
    tail = run_episode(env, ActionReplay(ep.actions[8:]), start=(head.obs, head.info))
    assert tail.steps == 12 and tail.done and np.array_equal(tail.obs, ep.obs)


def test_run_episodes_seeds_only_the_first_reset():
    a = [e.episode_return for e in run_episodes(_env(), lambda o: np.zeros(1), 3, seed=2)]
    env = _env()
    b = [run_episode(env, lambda o: np.zeros(1), seed=2 if i == 0 else None).episode_return for i in range(3)]
    assert a == b and len(set(a)) == 3


def test_with_info_passes_the_info():
    got = []
    run_episode(_env(), lambda o, info: got.append(info) or np.zeros(1), seed=0, with_info=True, max_steps=2)
    assert len(got) == 2 and all(isinstance(i, dict) for i in got)


def test_torch_free_modules_do_not_import_torch():
    code = ("import sys, agents, agents.rollout, agents.fileio, agents.metrics; "
            "print('torch' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
