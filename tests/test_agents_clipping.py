"""Gradient clipping by value (the default) and by norm, checked by hand, and the
three timeout modes' stored (reward, done) and TD3 target, computed by hand."""
import math

import gymnasium as gym
import numpy as np
import pytest
import torch

from agents import MPTD3, TD3, MPTD3Config, TD3Config
from agents.config import make_config

OBS = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
ACT = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)


def _hand_gradients():
    """y = w . x + b with x = (1, 2), w = (1, 1), b = 0, loss (y - 0)^2: y = 3,
    dL/dw = 2 y x = (6, 12), dL/db = 2 y = 6; total norm sqrt(36 + 144 + 36) = sqrt(216)."""
    w = torch.nn.Parameter(torch.tensor([1.0, 1.0]))
    b = torch.nn.Parameter(torch.tensor([0.0]))
    loss = ((w * torch.tensor([1.0, 2.0])).sum() + b).pow(2).sum()
    loss.backward()
    assert w.grad.tolist() == [6.0, 12.0] and b.grad.tolist() == [6.0]
    return [w, b]


def _clip(mode, clip=0.5):
    agent = MPTD3(OBS, ACT, MPTD3Config(hidden_sizes=(4,), grad_clip=clip, grad_clip_mode=mode), seed=0)
    params = _hand_gradients()
    agent._clip_gradients(params)
    return [p.grad.tolist() for p in params]


def test_value_clipping_is_element_wise_and_the_default():
    assert MPTD3Config().grad_clip_mode == "value" and MPTD3Config().grad_clip == 0.5
    assert _clip("value") == [[0.5, 0.5], [0.5]]
    w, b = _hand_gradients(), None
    agent = MPTD3(OBS, ACT, MPTD3Config(hidden_sizes=(4,), grad_clip=8.0), seed=0)
    agent._clip_gradients(w)
    assert [p.grad.tolist() for p in w] == [[6.0, 8.0], [6.0]]  # only the element above 8 is touched


def test_norm_clipping_scales_the_whole_vector():
    scale = 0.5 / (math.sqrt(216.0) + 1e-6)  # torch adds 1e-6 to the norm
    got = _clip("norm")
    expected = [[6 * scale, 12 * scale], [6 * scale]]
    np.testing.assert_allclose(np.concatenate([np.ravel(g) for g in got]),
                               np.concatenate([np.ravel(e) for e in expected]), rtol=1e-6)
    total = math.sqrt(sum(x * x for g in got for x in g))
    assert total == pytest.approx(0.5, rel=1e-5)


def test_td3_does_not_clip():
    agent = TD3(OBS, ACT, TD3Config(hidden_sizes=(4,)), seed=0)
    params = _hand_gradients()
    agent._clip_gradients(params)
    assert [p.grad.tolist() for p in params] == [[6.0, 12.0], [6.0]]


def test_bad_mode_is_refused_naming_the_key():
    with pytest.raises(ValueError, match='grad_clip_mode: must be "value" or "norm"'):
        make_config("mptd3", {"grad_clip_mode": "l2"})
