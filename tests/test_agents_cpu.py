"""bf16 only where the CPU has it: detection (monkeypatched) and the float32 fallback."""
from __future__ import annotations

import warnings

import pytest

from agents import cpu


@pytest.fixture(autouse=True)
def _fresh_cache():
    cpu.bf16_support.cache_clear()
    yield
    cpu.bf16_support.cache_clear()


def _fake(monkeypatch, flags: set[str], capability: str | None) -> None:
    monkeypatch.setattr(cpu, "cpu_flags", lambda path="/proc/cpuinfo": frozenset(flags))
    monkeypatch.setattr(cpu, "torch_capability", lambda: capability)


@pytest.mark.parametrize("flags, capability, native", [
    ({"avx2", "fma"}, "AVX2", False),                           # AMD EPYC / older Xeon: emulated
    ({"avx512f", "avx512_bf16"}, "AVX512", True),               # Cooper Lake / Zen 4
    ({"avx512f", "avx512_bf16", "amx_bf16"}, "AVX512", True),   # Sapphire Rapids
    ({"avx512f", "amx_bf16"}, "AVX2", False),                   # torch limited to AVX2 kernels
    ({"avx512f"}, "AVX512", False),                             # AVX-512 without its bf16 part
    (set(), None, False),                                       # no /proc/cpuinfo
])
def test_detection(monkeypatch, flags, capability, native):
    _fake(monkeypatch, flags, capability)
    support = cpu.bf16_support()
    assert support.native is native
    assert set(support.flags) == flags & set(cpu.NATIVE_FLAGS)
    assert ("native" in support.describe()) and (("NOT" in support.describe()) is not native)


def test_resolve_refuses_with_a_warning_where_emulated(monkeypatch):
    _fake(monkeypatch, {"avx2"}, "AVX2")
    with pytest.warns(cpu.Bf16FallbackWarning, match="float32"):
        assert cpu.resolve_bf16(True) is False
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert cpu.resolve_bf16(False) is False  # not asked: no warning


def test_resolve_allows_native(monkeypatch):
    _fake(monkeypatch, {"amx_bf16", "avx512_bf16"}, "AVX512")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert cpu.resolve_bf16(True) is True


def test_cpu_flags_reads_the_first_flags_line(tmp_path):
    info = tmp_path / "cpuinfo"
    info.write_text("processor\t: 0\nmodel name\t: X\nflags\t\t: fpu avx2 amx_bf16\n\nprocessor\t: 1\nflags\t: fpu\n")
    assert cpu.cpu_flags(str(info)) == frozenset({"fpu", "avx2", "amx_bf16"})
    assert cpu.cpu_flags(str(tmp_path / "missing")) == frozenset()


def _agent(bf16: bool):
    import gymnasium as gym
    import numpy as np

    from agents import TD3, make_config

    obs_space = gym.spaces.Box(-1.0, 1.0, (3,), np.float32)
    act_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
    agent = TD3(obs_space, act_space, make_config("td3", {"bf16": bf16, "batch_size": 8, "hidden_sizes": [16, 16]}), seed=0)
    rng = np.random.default_rng(0)
    for _ in range(16):
        agent.store(rng.uniform(-1, 1, 3), rng.uniform(-1, 1, 1), float(rng.normal()), rng.uniform(-1, 1, 3), False)
    return agent


def test_td3_bf16_falls_back_to_float32_where_emulated(monkeypatch):
    import torch

    _fake(monkeypatch, {"avx2"}, "AVX2")
    with pytest.warns(cpu.Bf16FallbackWarning):
        asked = _agent(bf16=True)
    assert asked.bf16_active is False and asked.config.bf16 is True  # the config still says what was asked
    plain = _agent(bf16=False)
    for _ in range(4):
        asked.update()
        plain.update()
    for p, q in zip(asked._online, plain._online):
        assert torch.equal(p, q)  # it really ran float32


def test_td3_bf16_used_where_native(monkeypatch):
    _fake(monkeypatch, {"amx_bf16"}, "AVX512")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        agent = _agent(bf16=True)
    assert agent.bf16_active is True
    agent.update()  # the autocast path runs (emulated, slowly, on a CPU without it)
