"""agents.rollout.run_batched: N envs in lockstep give every episode what one env gives, and what
run_episode gives for its seed; the hooks, stop and max_steps per episode. torch-free."""
import gymnasium as gym
import numpy as np

from agents.rollout import batch_policy, outcome_of, run_batched, run_episode

SEEDS = list(range(20, 29))


def _env():
    return gym.make("CartPole-v1", max_episode_steps=60)


def _policy(obs):  # a batch policy whose rows are independent, poor enough to end episodes at different steps
    return (np.asarray(obs)[:, 3] > 0.2).astype(np.int64)


def _key(ep):
    return ep.index, ep.seed, ep.steps, ep.episode_return, ep.terminated, ep.truncated, ep.obs.tobytes(), ep.outcome


class Sizes:
    def __init__(self, policy):
        self.policy, self.sizes = policy, []

    def __call__(self, obs):
        self.sizes.append(len(obs))
        return self.policy(obs)


def test_n_envs_one_env_and_run_episode_give_the_same_episodes():
    counting = Sizes(_policy)
    batched = run_batched([_env() for _ in range(4)], counting, SEEDS)
    one = run_batched([_env()], _policy, SEEDS)
    env = _env()
    single = [run_episode(env, lambda o: _policy(o[None])[0], seed=s, index=i) for i, s in enumerate(SEEDS)]
    assert [_key(e) for e in batched] == [_key(e) for e in one] == [_key(e) for e in single]
    assert [e.seed for e in batched] == SEEDS and [e.index for e in batched] == list(range(len(SEEDS)))
    # one call per step for the live episodes: 4 at first, fewer at the end, as many rows as steps
    assert counting.sizes[0] == 4 and counting.sizes[-1] < 4 and sum(counting.sizes) == sum(e.steps for e in one)
    assert len({e.steps for e in one}) > 1 and {e.outcome for e in one} == {"terminated", "timeout"}


def test_hooks_see_each_episode_in_step_order():
    seen = {}
    before = []

    def on_reset(ep):
        seen[ep.index] = [("reset", ep.seed, ep.reset_obs.tobytes())]

    def on_step(ep, t):
        assert t.index == ep.steps  # the counters move on after the hook
        seen[ep.index].append(("step", t.index, t.reward))

    ended = []
    eps = run_batched([_env(), _env(), _env()], _policy, SEEDS, before_reset=before.append, on_reset=on_reset,
                      on_step=on_step, on_end=ended.append)
    assert sorted(before) == list(range(len(SEEDS))) and before[:3] == [0, 1, 2]
    assert sorted(e.index for e in ended) == list(range(len(SEEDS))) and all(e.done for e in ended)
    for ep in eps:
        steps = seen[ep.index][1:]
        assert seen[ep.index][0][:2] == ("reset", ep.seed)
        assert [s[1] for s in steps] == list(range(ep.steps))
        assert sum(float(s[2]) for s in steps) == ep.episode_return


def test_stop_cuts_every_live_episode_short_and_max_steps_moves_on():
    calls = []
    eps = run_batched([_env(), _env()], Sizes(_policy), SEEDS, stop=lambda: len(calls) >= 5,
                      on_step=lambda ep, t: calls.append(ep.index))
    assert len(eps) == 2 and not any(e.done for e in eps) and all(e.outcome == "running" for e in eps)
    eps = run_batched([_env(), _env()], _policy, SEEDS, max_steps=7)
    assert len(eps) == len(SEEDS) and all(e.steps == 7 and not e.done for e in eps)
    env = _env()
    head = run_episode(env, lambda o: _policy(o[None])[0], seed=SEEDS[3], max_steps=7)
    assert eps[3].obs.tobytes() == head.obs.tobytes()


def test_batch_policy_calls_a_one_observation_policy_row_by_row():
    got = []
    policy = batch_policy(lambda o: got.append(o.shape) or np.int64(o[2] > 0))
    assert policy(np.zeros((3, 4), np.float32)).shape == (3,) and got == [(4,)] * 3


def test_outcome_fallback():
    assert outcome_of({"outcome": "captured"}, True, False) == "captured"
    assert outcome_of({}, True, False) == "terminated" and outcome_of({}, False, True) == "timeout"
    assert outcome_of({"outcome": None}, False, False) == "running"
