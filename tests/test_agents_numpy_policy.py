"""The numpy actor: the torch actor's actions to float32 rounding, batch rows exactly as single calls."""
from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")
from agents.checkpoint import Policy  # noqa: E402
from agents.networks import Actor  # noqa: E402
from agents.numpy_policy import NumpyPolicy  # noqa: E402


@pytest.fixture()
def pair():
    torch.manual_seed(0)
    actor = Actor(20, 2, (400, 300))
    low, high = np.array([-1.0, -2.0], np.float32), np.array([1.0, 0.5], np.float32)
    return Policy(actor, low, high, "td3", {}, {}), NumpyPolicy.from_actor(actor, low, high)


def test_matches_torch_policy(pair):
    torch_policy, numpy_policy = pair
    obs = np.random.default_rng(0).uniform(-3, 3, (64, 20)).astype(np.float32)
    np.testing.assert_allclose(numpy_policy(obs), torch_policy(obs), rtol=0, atol=2e-5)
    np.testing.assert_allclose(numpy_policy(obs[0]), torch_policy(obs[0]), rtol=0, atol=2e-5)
    assert numpy_policy(obs).dtype == np.float32 and numpy_policy(obs[0]).shape == (2,)


def test_batch_rows_bit_identical_to_single_calls(pair):
    _, numpy_policy = pair
    obs = np.random.default_rng(1).uniform(-3, 3, (97, 20)).astype(np.float32)
    singles = np.stack([numpy_policy(o) for o in obs])
    for n in (1, 2, 3, 8, 31, 64, 97):
        assert np.array_equal(numpy_policy(obs[:n]), singles[:n]), n
    assert np.array_equal(numpy_policy(obs[5:6])[0], singles[5])


def test_from_policy_keeps_metadata_and_rejects_bad_shapes(pair):
    torch_policy, _ = pair
    numpy_policy = NumpyPolicy.from_policy(torch_policy)
    assert numpy_policy.algo == "td3" and numpy_policy.obs_dim == 20 and numpy_policy.act_dim == 2
    with pytest.raises(ValueError, match="obs_dim 20"):
        numpy_policy(np.zeros(21, np.float32))
    with pytest.raises(ValueError, match="chain"):
        NumpyPolicy([(np.zeros((3, 4)), np.zeros(4)), (np.zeros((5, 2)), np.zeros(2))], [-1, -1], [1, 1])
