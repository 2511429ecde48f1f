"""Replay buffer and MPTD3 pools: routing (Algorithm 1 steps 3, 13) and Eq. 22 sampling."""
import numpy as np
import pytest

from agents.buffers import ExperiencePools, ReplayBuffer, eq22_counts


def _add(store, rewards, terminated=False):
    for r in rewards:
        store.add(np.full(3, r, np.float32), np.zeros(2, np.float32), float(r), np.full(3, r, np.float32), terminated)


def _rewards(buffer):
    return buffer.ordered()[2].tolist()


def test_temporary_pool_overflow_goes_to_success_oldest_first():
    pools = ExperiencePools(3, 2, temporary_size=3, success_size=100, failure_size=100)
    _add(pools, range(5))
    assert _rewards(pools.success_pool) == [0, 1]
    assert _rewards(pools.temporary_pool) == [2, 3, 4]
    assert len(pools.failure_pool) == 0


@pytest.mark.parametrize("success, timeout, timeout_to_success, destination", [
    (True, False, False, "success"),     # capture
    (False, False, False, "failure"),    # collision / out of bounds
    (False, True, False, "failure"),     # timeout, default rule (D)
    (False, True, True, "success"),      # timeout, configured to count as success
])
def test_episode_end_routes_temporary_pool(success, timeout, timeout_to_success, destination):
    pools = ExperiencePools(3, 2, temporary_size=4, success_size=100, failure_size=100,
                            timeout_to_success=timeout_to_success)
    _add(pools, [10, 11, 12, 13, 14, 15])  # 10, 11 overflow to success
    pools.end_episode(success=success, timeout=timeout)
    assert len(pools.temporary_pool) == 0
    expected = {"success": [10, 11], "failure": []}
    expected[destination] = expected[destination] + [12, 13, 14, 15]
    assert _rewards(pools.success_pool) == expected["success"]
    assert _rewards(pools.failure_pool) == expected["failure"]


def test_discard_episode_drops_only_the_open_episode():
    pools = ExperiencePools(3, 2, temporary_size=2, success_size=10, failure_size=10)
    _add(pools, [1, 2, 3])
    pools.discard_episode()
    assert _rewards(pools.success_pool) == [1] and len(pools.temporary_pool) == 0


@pytest.mark.parametrize("n_success, n_failure, expected", [
    (0, 0, (0, 0)),
    (10_000, 10_000, (218, 38)),      # round(0.85 * 256) = 218
    (10, 10_000, (10, 246)),          # few successes: the failure pool fills the batch
    (10_000, 5, (251, 5)),            # few failures: the rest from the success pool
    (0, 300, (0, 256)),
    (300, 0, (256, 0)),
    (100, 100, (100, 100)),           # together fewer than B: everything they hold
    (218, 38, (218, 38)),
    (1, 255, (1, 255)),
])
def test_eq22_counts(n_success, n_failure, expected):
    assert eq22_counts(256, n_success, n_failure, 0.85) == expected


def test_eq22_counts_properties():
    rng = np.random.default_rng(0)
    for _ in range(2000):
        batch, ds, df = int(rng.integers(1, 300)), int(rng.integers(0, 400)), int(rng.integers(0, 400))
        beta = float(rng.uniform())
        b1, b2 = eq22_counts(batch, ds, df, beta)
        assert 0 <= b1 <= ds and 0 <= b2 <= df
        assert b1 + b2 == min(batch, ds + df)
        if ds >= round(beta * batch) and df >= batch - round(beta * batch):
            assert (b1, b2) == (round(beta * batch), batch - round(beta * batch))


@pytest.mark.parametrize("n_success, n_failure", [(256, 0), (0, 256), (5, 251), (251, 5), (1000, 1000), (3, 600)])
def test_batch_is_always_B_once_pools_hold_B(n_success, n_failure):
    pools = ExperiencePools(3, 2, temporary_size=10, success_size=2000, failure_size=2000)
    _add(pools.success_pool, [1.0] * n_success)
    _add(pools.failure_pool, [-1.0] * n_failure)
    assert pools.can_sample(256)
    batch = pools.sample(256, np.random.default_rng(0))
    b1, b2 = eq22_counts(256, n_success, n_failure, 0.85)
    assert batch.observations.shape == (256, 3) and batch.actions.shape == (256, 2)
    assert batch.rewards.shape == (256,) and batch.terminated.shape == (256,)
    assert (batch.rewards == 1).sum() == b1 and (batch.rewards == -1).sum() == b2


def test_pool_sampling_needs_B_and_ignores_the_temporary_pool():
    pools = ExperiencePools(3, 2, temporary_size=500, success_size=100, failure_size=100)
    _add(pools, [0.0] * 400)
    assert not pools.can_sample(256)
    with pytest.raises(ValueError, match="hold only 0"):
        pools.sample(256, np.random.default_rng(0))


def test_pool_takes_every_transition_when_b_equals_its_size():
    pools = ExperiencePools(3, 2, temporary_size=10, success_size=100, failure_size=100)
    _add(pools.success_pool, range(8))
    _add(pools.failure_pool, [-1.0] * 100)
    batch = pools.sample(16, np.random.default_rng(1))
    assert sorted(batch.rewards[:8].tolist()) == list(range(8))  # without replacement


def test_replay_buffer_ring_and_state_round_trip():
    buf = ReplayBuffer(4, 3, 2)
    _add(buf, range(6), terminated=True)
    assert len(buf) == 4 and _rewards(buf) == [2, 3, 4, 5]
    other = ReplayBuffer(4, 3, 2)
    other.load_state_arrays(buf.state_arrays())
    assert _rewards(other) == [2, 3, 4, 5] and other.term[:4].tolist() == [1, 1, 1, 1]
    with pytest.raises(ValueError, match="capacity"):
        ReplayBuffer(5, 3, 2).load_state_arrays(buf.state_arrays())
    batch = buf.sample(7, np.random.default_rng(0))
    assert batch.rewards.shape == (7,) and set(batch.rewards.tolist()) <= {2, 3, 4, 5}


def test_pools_state_round_trip():
    pools = ExperiencePools(3, 2, temporary_size=2, success_size=10, failure_size=10)
    _add(pools, [1, 2, 3, 4])
    pools.end_episode(success=False, timeout=False)
    _add(pools, [5])
    other = ExperiencePools(3, 2, temporary_size=2, success_size=10, failure_size=10)
    other.load_state_arrays(pools.state_arrays())
    for name in ("temporary_pool", "success_pool", "failure_pool"):
        assert _rewards(getattr(other, name)) == _rewards(getattr(pools, name))
