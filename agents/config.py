"""Hyperparameters of TD3 and MPTD3 as frozen dataclasses (defaults: the paper's Table 1).

Config is data: load it from JSON (``load_config``), override single fields with
``key=value`` strings (``apply_overrides``, what ``uavsim train --set`` uses). Unknown keys and
values of the wrong type are rejected with a ``ValueError`` naming the key.

Action units: the agents work in normalised actions, the env's Box mapped to [-1, 1]; all
noise levels below are in those units.
"""
from __future__ import annotations

import dataclasses
import json
import math
import types
import typing
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from agents.fileio import read_json_object


TIMEOUT_MODES = ("truncate", "terminal", "fail")


@dataclass(frozen=True)
class TD3Config:
    """TD3 (Fujimoto et al. 2018), the paper's baseline: one replay pool, no gradient clipping."""

    learning_rate: float = 3e-4
    """lr: Adam step size of the actor and the critics (Table 1)."""
    batch_size: int = 256
    """B: transitions per gradient step (Table 1)."""
    gamma: float = 0.99
    """Discount factor (Table 1)."""
    tau: float = 0.005
    """Soft target update rate: target <- tau * online + (1 - tau) * target (Table 1)."""
    policy_delay: int = 2
    """d: one actor and target update every d critic updates (Table 1)."""
    exploration_noise: float = 0.1
    """sigma: std of the Gaussian noise added to the actor's action while training (Table 1)."""
    target_noise: float = 0.2
    """sigma~: std of the target policy smoothing noise (Table 1)."""
    target_noise_clip: float = 0.5
    """c: the smoothing noise is clipped to [-c, c] (Table 1)."""
    hidden_sizes: tuple[int, ...] = (400, 300)
    """Hidden layer widths of the actor and of each critic, ReLU between (Sec. 4.3)."""
    buffer_size: int = 1_000_000
    """Replay capacity in transitions (TD3 only; MPTD3 uses the pool sizes below)."""
    learning_starts: int = 2000
    """Warm-up: env steps with uniformly random actions and no updates before the first
    gradient step (D; the paper is silent; 2000 = four full 500-step episodes)."""
    gradient_steps: int = 1
    """Gradient steps per env step (one, as in Algorithm 1)."""
    warmup_actions: str = "random"
    """How the warm-up's ``learning_starts`` steps act: "random" (uniformly random actions, the
    paper's and SB3's warm-up) or "policy" (the agent's own exploring actions, pi(o) + N(0, sigma):
    for fine-tuning a trained agent, whose replay then starts with the flights of the policy being
    tuned instead of random ones)."""
    actor_warmup_updates: int = 0
    """Critic updates before the first actor update (and target update): with ``--init-from``,
    the critics first fit the new map's returns while the actor stays the trained one. 0: the
    actor is updated from the first update on, every ``policy_delay`` (TD3)."""
    bc_alpha: float = 0.0
    """TD3+BC's alpha (Fujimoto & Gu 2021, not in the paper): above 0 the actor loss is
    ``-lambda Q_1(o, pi(o)) + (pi(o) - a)^2`` over the batch, lambda = alpha / mean |Q_1(o, pi(o))|,
    which keeps the actor near the replay's actions while it follows the critics (for
    ``--init-from`` after a policy warm-up: near the trained agent's own flights). Fujimoto & Gu use
    2.5; a smaller alpha holds the actor closer. 0 (default): TD3's actor loss, ``-Q_1(o, pi(o))``."""
    grad_clip: float | None = None
    """g_clip: clip actor and critic gradients at this bound; None = no clipping (TD3)."""
    grad_clip_mode: str = "value"
    """How grad_clip applies: "value" (each gradient element clipped to [-g_clip, g_clip]: the
    literal reading of Sec. 4.3, default) or "norm" (the total L2 norm of each optimizer's
    parameters scaled down to g_clip: the shipped mptd3-norm-simple, D)."""
    timeout_mode: str = "truncate"
    """How a timeout (truncated, not terminated) is learned from (D): "truncate" (the reward as
    given, bootstrapped: the modern convention, default), "terminal" (done = 1 in the target,
    as code of the paper's era treated a time limit) or "fail" (done = 1 and the reward minus
    ``timeout_penalty``: Eq. 10 knows only success and failure). The env is unchanged by it."""
    timeout_penalty: float | None = None
    """Subtracted from a timeout's reward in timeout_mode "fail" (the UAV app sets it to the
    scenario's k_T); required there, unused otherwise."""
    bf16: bool = False
    """Run the update's forward passes under torch.autocast("cpu", bfloat16) (speed option;
    see docs/BENCHMARK_TRAIN.md), only on CPUs with native bf16: elsewhere it warns and runs
    float32 (``agents.cpu.resolve_bf16``). Acting and the weights stay float32."""

    def __post_init__(self) -> None:
        def need(ok: bool, name: str, what: str) -> None:
            if not ok:
                raise ValueError(f"{name}: {what}, got {getattr(self, name)!r}")

        need(self.learning_rate > 0, "learning_rate", "must be > 0")
        need(self.batch_size >= 1, "batch_size", "must be >= 1")
        need(0 <= self.gamma <= 1, "gamma", "must be in [0, 1]")
        need(0 < self.tau <= 1, "tau", "must be in (0, 1]")
        need(self.policy_delay >= 1, "policy_delay", "must be >= 1")
        need(self.exploration_noise >= 0, "exploration_noise", "must be >= 0")
        need(self.target_noise >= 0, "target_noise", "must be >= 0")
        need(self.target_noise_clip >= 0, "target_noise_clip", "must be >= 0")
        need(len(self.hidden_sizes) >= 1 and all(h >= 1 for h in self.hidden_sizes),
             "hidden_sizes", "must be a non-empty list of positive widths")
        need(self.buffer_size >= 1, "buffer_size", "must be >= 1")
        need(self.learning_starts >= 0, "learning_starts", "must be >= 0")
        need(self.gradient_steps >= 1, "gradient_steps", "must be >= 1")
        need(self.warmup_actions in ("random", "policy"), "warmup_actions", 'must be "random" or "policy"')
        need(self.actor_warmup_updates >= 0, "actor_warmup_updates", "must be >= 0")
        need(self.bc_alpha >= 0, "bc_alpha", "must be >= 0")
        need(self.grad_clip is None or self.grad_clip > 0, "grad_clip", "must be > 0 or null")
        need(self.grad_clip_mode in ("norm", "value"), "grad_clip_mode", 'must be "value" or "norm"')
        need(self.timeout_mode in TIMEOUT_MODES, "timeout_mode", 'must be "truncate", "terminal" or "fail"')
        need(self.timeout_penalty is None or self.timeout_penalty >= 0, "timeout_penalty", "must be >= 0 or null")
        need(self.timeout_mode != "fail" or self.timeout_penalty is not None, "timeout_penalty",
             'must be set (the failure penalty, e.g. k_T) when timeout_mode is "fail"')


@dataclass(frozen=True)
class MPTD3Config(TD3Config):
    """MPTD3 (Sec. 4): TD3 + temporary/success/failure pools (Eq. 22) + gradient clipping."""

    grad_clip: float | None = 0.5
    """g_clip: gradient clipping bound (Table 1), applied as grad_clip_mode says (element-wise by default)."""
    temporary_pool_size: int = 200
    """M_t: FIFO capacity of the temporary pool; its overflow (oldest) goes to the success
    pool (Table 1)."""
    success_pool_size: int = 1_000_000
    """M_s: capacity of the success pool (Table 1)."""
    failure_pool_size: int = 1_000_000
    """M_f: capacity of the failure pool (Table 1)."""
    success_ratio: float = 0.85
    """beta: share of each batch drawn from the success pool (Eq. 22, Table 1)."""
    timeout_pool: str = "failure"
    """Where the temporary pool goes when an episode times out: "failure" (D) or "success"."""

    def __post_init__(self) -> None:
        super().__post_init__()
        for name in ("temporary_pool_size", "success_pool_size", "failure_pool_size"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name}: must be >= 1, got {getattr(self, name)!r}")
        if not 0 <= self.success_ratio <= 1:
            raise ValueError(f"success_ratio: must be in [0, 1], got {self.success_ratio!r}")
        if self.timeout_pool not in ("failure", "success"):
            raise ValueError(f'timeout_pool: must be "failure" or "success", got {self.timeout_pool!r}')


def config_class(algo: str) -> type[TD3Config]:
    """The config dataclass of ``algo`` (from ``agents.registry``)."""
    from agents.registry import config_class as registered

    return registered(algo)


def _coerce(cls: type, name: str, value: Any, where: str) -> Any:
    """Check ``value`` against the annotated type of field ``name``; ints are accepted as floats."""
    hint = typing.get_type_hints(cls)[name]
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    allowed = args if origin in (typing.Union, types.UnionType) else (hint,)
    if value is None:
        if type(None) in allowed:
            return None
        raise ValueError(f"{where}{name}: must not be null")
    for t in allowed:
        if t is float and isinstance(value, (int, float)) and not isinstance(value, bool):
            if not math.isfinite(value):
                raise ValueError(f"{where}{name}: must be finite, got {value!r}")
            return float(value)
        if t is int and isinstance(value, int) and not isinstance(value, bool):
            return value
        if t is int and isinstance(value, float) and value.is_integer():
            return int(value)  # JSON 1e6
        if t is bool and isinstance(value, bool):
            return value
        if t is str and isinstance(value, str):
            return value
        if typing.get_origin(t) is tuple and isinstance(value, (list, tuple)):
            if all(isinstance(v, int) and not isinstance(v, bool) for v in value):
                return tuple(value)
    expected = " or ".join("null" if t is type(None) else "list of int" if typing.get_origin(t) is tuple
                           else t.__name__ for t in allowed)
    raise ValueError(f"{where}{name}: expected {expected}, got {value!r}")


def make_config(algo: str, values: dict[str, Any] | None = None, *, where: str = "") -> TD3Config:
    """Build the config of ``algo`` from a dict; unknown keys raise ``ValueError``."""
    cls = config_class(algo)
    fields = {f.name for f in dataclasses.fields(cls)}
    values = dict(values or {})
    unknown = sorted(set(values) - fields)
    if unknown:
        raise ValueError(f"{where}{unknown[0]}: unknown {algo} config key (known: {', '.join(sorted(fields))})")
    kwargs = {k: _coerce(cls, k, v, where) for k, v in values.items()}
    try:
        return cls(**kwargs)
    except ValueError as exc:
        raise ValueError(f"{where}{exc}") from None


def parse_key_value(text: str, error: str) -> tuple[str, Any]:
    """``"key=value"`` -> (key, value); the value is read as JSON when it parses, else kept as the
    string (a bare word). ``ValueError(error)`` without an ``=`` or a key. The one reading of
    ``--set`` here and of the application's ``--env-kwargs``."""
    key, sep, raw = text.partition("=")
    key = key.strip()
    if not sep or not key:
        raise ValueError(error)
    try:
        value = json.loads(raw)
    except json.JSONDecodeError:
        value = raw
    return key, value


def _check_part(algo: str, values: dict[str, Any], where: str) -> None:
    """Report a file's or one --set's errors against it; whether timeout_mode "fail" has its
    timeout_penalty is a property of the whole config, checked once everything is merged."""
    probe = dict(values)
    if probe.get("timeout_mode") == "fail":
        probe.setdefault("timeout_penalty", 0.0)
    make_config(algo, probe, where=where)


def load_config(algo: str, path: str | Path | None = None, overrides: list[str] | tuple[str, ...] = (), *,
                timeout_penalty: float | None = None) -> TD3Config:
    """The config of ``algo``: defaults, then the JSON object in ``path``, then ``key=value`` overrides.

    ``timeout_penalty``: used when the result has timeout_mode "fail" and sets no penalty itself
    (an application passes its task's failure penalty, e.g. the UAV map's k_T)."""
    values: dict[str, Any] = {}
    if path is not None:
        data = read_json_object(path, f"the config must be a JSON object of {algo} config keys")
        _check_part(algo, data, f"{path}: ")
        values.update(data)
    for text in overrides:
        key, value = parse_key_value(text, f"--set {text!r}: expected key=value")
        _check_part(algo, {key: value}, "--set ")
        values[key] = value
    if values.get("timeout_mode") == "fail" and values.get("timeout_penalty") is None and timeout_penalty is not None:
        values["timeout_penalty"] = timeout_penalty
    return make_config(algo, values)


def config_to_dict(config: TD3Config) -> dict[str, Any]:
    """JSON-ready dict (tuples become lists)."""
    return {k: list(v) if isinstance(v, tuple) else v for k, v in dataclasses.asdict(config).items()}
