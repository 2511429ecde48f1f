"""Stable-Baselines3 model zips as policies: ``uavsim evaluate / record / watch MODEL.zip``.

A model trained with SB3 on ``uavsim/Pursuit-v0`` and saved with ``model.save("m.zip")`` flies
wherever a CHECKPOINT is asked for::

    from stable_baselines3 import SAC
    model = SAC("MlpPolicy", gym.make("uavsim/Pursuit-v0")).learn(100_000)
    model.save("sac-simple.zip")         # then: uavsim evaluate sac-simple.zip --scenario complex

**A zip is data: nothing in it is unpickled, and SB3 is not imported.** SB3's ``load`` unpickles
the zip's ``data`` fields (spaces, schedules, the policy class), so a shared zip can run any code
when loaded that way. Here the deterministic actor is rebuilt in plain torch instead:

- weights: ``policy.pth``, read with ``torch.load(..., weights_only=True)``;
- spaces: the plain JSON fields SB3 writes beside each pickle (``_shape``, ``dtype``, the ``low``
  and ``high`` arrays as text); the policy class: the module and name a pickled class reference
  holds, read with ``pickletools`` (which parses opcodes and never imports or calls anything);
- the network: the layer sizes from the weight shapes, the activation from ``policy_kwargs``'
  ``activation_fn`` text (SB3's defaults otherwise: ReLU for TD3/DDPG/SAC, Tanh for PPO/A2C).

The actors (``MlpPolicy`` only), as SB3's ``predict(obs, deterministic=True)`` computes them:
TD3 / DDPG ``actor.mu`` (an MLP ending in tanh), SAC ``actor.latent_pi`` then ``actor.mu``, tanh;
both unscaled from [-1, 1] to the action Box; PPO / A2C ``mlp_extractor.policy_net`` then
``action_net`` (the Gaussian's mean), clipped to the action Box. Each observation of a batch is
computed alone, as SB3's own predict loop does, so the actions are SB3's to the last bit.
``check_spaces`` refuses a model whose spaces do not fit the env, naming the file.

Refused, with the reason and what to do (``Sb3ZipError``, naming the file): another policy class
(``CnnPolicy``, ``MultiInputPolicy``, a custom one), a custom features extractor, SAC with gSDE,
non-Box spaces (Dict, Discrete), a zip whose spaces are only pickled (older SB3: load and save it
again with SB3 in a Python process you trust), over-large entries (a zip bomb's claims). A model
trained under ``VecNormalize`` needs its saved statistics, which a zip does not hold (give a model
trained on the raw env).
"""
from __future__ import annotations

import base64
import binascii
import contextlib
import io
import json
import os
import pickletools
import re
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

ALGORITHMS = ("TD3", "SAC", "PPO", "A2C", "DDPG")
"""The SB3 algorithms whose ``MlpPolicy`` zips fly."""
MAX_ZIP_BYTES = 1 << 30
"""A zip file larger than this (1 GiB) is refused unread (a 256-256 SAC is about 3 MB)."""
MAX_DATA_BYTES = 16 << 20
"""The ``data`` JSON entry's limit (16 MiB; SB3 writes tens of kB)."""
MAX_POLICY_BYTES = 512 << 20
"""The ``policy.pth`` entry's limit (512 MiB), and that of the tensors inside it together."""
MAX_MEMBERS = 64
"""SB3 writes 6-8 entries; a zip listing more is no SB3 save."""

_POLICY_CLASSES = {
    ("stable_baselines3.td3.policies", "TD3Policy"): "td3",
    ("stable_baselines3.sac.policies", "SACPolicy"): "sac",
    ("stable_baselines3.common.policies", "ActorCriticPolicy"): "on-policy",
}
"""The ``MlpPolicy`` classes: (module, class name) -> the actor's layout."""
_ACTIVATIONS = ("ReLU", "Tanh", "ELU", "LeakyReLU", "GELU", "SiLU", "Sigmoid", "Softplus", "Mish", "SELU", "CELU")
"""``torch.nn`` activations SB3's ``activation_fn`` may name (used with their default arguments)."""
_FLATTEN = "<class 'stable_baselines3.common.torch_layers.FlattenExtractor'>"
TRUSTED_WAY = ("to fly it anyway, run it with stable_baselines3 in a Python process you trust "
               "(model = SAC.load(path); model.predict(obs, deterministic=True)): SB3's load unpickles "
               "the zip, which can run any code the file holds")


class Sb3ZipError(ValueError):
    """A Stable-Baselines3 zip that is not flown: ``"<path>: <what is wrong>"``."""

    def __init__(self, path: str | os.PathLike, problem: str) -> None:
        super().__init__(f"{path}: {problem}")
        self.path, self.problem = str(path), problem


def is_sb3_zip(path: str | os.PathLike) -> bool:
    """A file that is a zip holding SB3's ``data`` entry and a ``policy.pth`` (read without SB3)."""
    path = Path(path)
    with contextlib.suppress(OSError):
        if not path.is_file():
            return False
        with path.open("rb") as f:
            if f.read(2) != b"PK":
                return False
    with contextlib.suppress(Exception):
        with zipfile.ZipFile(path) as z:
            names = set(z.namelist())
            return "data" in names and any(n.endswith("policy.pth") for n in names)
    return False


def _read_member(path, z: zipfile.ZipFile, name: str, limit: int) -> bytes:
    """Entry ``name``, refusing it when its header claims over ``limit`` bytes. A header that lies
    (claims little, inflates to gigabytes) is stopped by zipfile itself at the claimed size, where
    the CRC fails; the bytes read are capped at ``limit`` + 1 besides."""
    try:
        info = z.getinfo(name)
    except KeyError:
        raise Sb3ZipError(path, f"is no Stable-Baselines3 save: it has no {name!r} entry") from None
    if info.file_size > limit:
        raise Sb3ZipError(path, f"entry {name!r} claims {info.file_size:,} bytes, over the {limit:,} this reader "
                                "accepts (SB3 saves are far smaller): refusing to inflate it")
    try:
        with z.open(info) as f:
            raw = f.read(limit + 1)
    except (zipfile.BadZipFile, OSError, EOFError, ValueError, NotImplementedError) as exc:
        raise Sb3ZipError(path, f"entry {name!r} is unreadable (corrupt zip?): {exc}") from None
    if len(raw) > limit:
        raise Sb3ZipError(path, f"entry {name!r} inflates past {limit:,} bytes although its header says "
                                f"{info.file_size:,}: refusing it")
    return raw


def _torch_zip_problem(raw: bytes, limit: int) -> str | None:
    """Why torch bytes ``raw`` are refused before ``torch.load`` sees them: not torch's zip format
    (all torch >= 1.6 writes), or records claiming more than ``limit`` bytes together (torch would
    allocate what a record claims)."""
    try:
        with zipfile.ZipFile(io.BytesIO(raw)) as z:
            infos = z.infolist()
    except (zipfile.BadZipFile, OSError, ValueError, EOFError):
        return "not a torch zip file (torch.save's format since torch 1.6)"
    claimed = sum(i.file_size for i in infos)
    if claimed > limit:
        return f"its records claim {claimed:,} bytes, over the {limit:,} accepted"
    return None


def _read_zip(path: str | os.PathLike) -> tuple[dict[str, Any], bytes]:
    """(the ``data`` JSON, the ``policy.pth`` bytes), with their sizes checked."""
    from agents.fileio import file_problem

    problem = file_problem(path)
    if problem is not None:
        raise Sb3ZipError(path, f"cannot read: {problem}")
    size = os.stat(path).st_size
    if size > MAX_ZIP_BYTES:
        raise Sb3ZipError(path, f"{size:,} bytes, over the {MAX_ZIP_BYTES:,} this reader accepts for a model zip")
    try:
        with zipfile.ZipFile(path) as z:
            if len(z.infolist()) > MAX_MEMBERS:
                raise Sb3ZipError(path, f"{len(z.infolist())} entries: no Stable-Baselines3 save has more than a few")
            raw_data = _read_member(path, z, "data", MAX_DATA_BYTES)
            raw_policy = _read_member(path, z, "policy.pth", MAX_POLICY_BYTES)
    except (zipfile.BadZipFile, OSError, EOFError) as exc:
        raise Sb3ZipError(path, f"not a readable zip (truncated or corrupt?): {exc}") from None
    try:
        data = json.loads(raw_data.decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise Sb3ZipError(path, f"entry 'data' is not UTF-8 text (byte {exc.start})") from None
    except json.JSONDecodeError as exc:
        raise Sb3ZipError(path, f"entry 'data' is not JSON: {exc.msg} (line {exc.lineno})") from None
    except RecursionError:
        raise Sb3ZipError(path, "entry 'data' is JSON nested too deep to read (SB3 nests 3 levels)") from None
    if not isinstance(data, dict):
        raise Sb3ZipError(path, f"entry 'data' must be a JSON object, got {type(data).__name__}")
    return data, raw_policy


def _read_weights(path, raw: bytes) -> dict[str, Any]:
    import torch

    problem = _torch_zip_problem(raw, MAX_POLICY_BYTES)
    if problem is not None:
        raise Sb3ZipError(path, f"entry 'policy.pth' is refused: {problem}")
    try:
        state = torch.load(io.BytesIO(raw), map_location="cpu", weights_only=True)
    except Exception as exc:  # pickled code, truncation, garbage: weights_only refuses them all
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise Sb3ZipError(path, f"entry 'policy.pth' is not a readable state dict of tensors: {first[:200]}") from None
    if not isinstance(state, dict) or not all(isinstance(k, str) and isinstance(v, torch.Tensor)
                                              for k, v in state.items()):
        raise Sb3ZipError(path, "entry 'policy.pth' must map parameter names to tensors")
    return state


def read_data(path: str | os.PathLike) -> dict[str, Any]:
    """The zip's ``data`` JSON (SB3's description of the model), read as JSON only; {} when unreadable."""
    with contextlib.suppress(Exception):
        with zipfile.ZipFile(path) as z:
            data = json.loads(_read_member(path, z, "data", MAX_DATA_BYTES).decode("utf-8"))
            return data if isinstance(data, dict) else {}
    return {}


def pickled_class(entry: Any) -> tuple[str, str] | None:
    """(module, name) of a class that an SB3 ``:serialized:`` field references, read from the
    pickle's opcodes (``pickletools.genops`` parses, never imports or calls); None for anything
    that is not one plain class reference."""
    text = entry.get(":serialized:") if isinstance(entry, dict) else None
    if not isinstance(text, str) or len(text) > 4096:
        return None
    try:
        raw = base64.b64decode(text, validate=True)
        strings: list[str] = []
        found: tuple[str, str] | None = None
        for op, arg, _ in pickletools.genops(raw):
            if op.name in ("PROTO", "FRAME", "MEMOIZE", "PUT", "BINPUT", "LONG_BINPUT"):
                continue
            if op.name == "STOP":
                return found
            if found is not None:  # anything after the reference (a call: REDUCE): not a plain class
                return None
            if op.name in ("SHORT_BINUNICODE", "BINUNICODE", "UNICODE", "BINUNICODE8"):
                strings.append(arg)
            elif op.name == "STACK_GLOBAL" and len(strings) == 2:
                found = (strings[0], strings[1])
            elif op.name == "GLOBAL" and not strings:
                module, _, name = str(arg).partition(" ")
                found = (module, name)
            else:
                return None
    except (binascii.Error, ValueError, TypeError):
        return None
    return None


def guess_algorithm(data: dict[str, Any]) -> str | None:
    """The SB3 algorithm that saved ``data`` (TD3, DDPG, SAC, PPO, A2C); None when its policy class
    is none of theirs. TD3 and DDPG share a policy class (DDPG is TD3 with one critic and no
    delay), as PPO and A2C do (PPO's data has ``clip_range``); the actions do not depend on which."""
    found = pickled_class(data.get("policy_class"))
    kind = _POLICY_CLASSES.get(found) if found else None
    if kind == "td3":
        kwargs = data.get("policy_kwargs") if isinstance(data.get("policy_kwargs"), dict) else {}
        return "DDPG" if kwargs.get("n_critics") == 1 and data.get("policy_delay") == 1 else "TD3"
    if kind == "sac":
        return "SAC"
    if kind == "on-policy":
        return "PPO" if "clip_range" in data or "n_epochs" in data else "A2C"
    return None


# ------------------------------------------------------------------------------ spaces
_SPACE_TYPE = re.compile(r"<class '(?:gymnasium|gym)\.spaces\.(\w+)\.(\w+)'>")
_NUMBER = re.compile(r"^[-+]?(?:inf|nan|(?:\d+\.?\d*|\.\d+)(?:e[-+]?\d+)?)$", re.IGNORECASE)


def _array(path, text: Any, n: int, where: str) -> np.ndarray:
    """numpy's printed array (``str(arr)``: "[-1. -1.]") -> float64 values, exactly ``n`` of them."""
    if not isinstance(text, str) or len(text) > 64 * (n + 1):
        raise Sb3ZipError(path, f"data: {where}: expected numpy's text of {n} numbers, got {str(text)[:60]!r}")
    tokens = text.replace("[", " ").replace("]", " ").split()
    if len(tokens) != n or not all(_NUMBER.match(t) for t in tokens):
        raise Sb3ZipError(path, f"data: {where}: expected {n} numbers, got {text[:80]!r} ('...' means numpy "
                                "shortened it: an observation that large is not this env's)")
    return np.array([float(t) for t in tokens])


def _box(path, data: dict[str, Any], key: str):
    """The gymnasium Box that ``data[key]``'s plain fields describe (no unpickling)."""
    import gymnasium as gym

    entry = data.get(key)
    if not isinstance(entry, dict):
        raise Sb3ZipError(path, f"data: {key}: missing")
    m = _SPACE_TYPE.fullmatch(str(entry.get(":type:", "")))
    kind = m.group(2) if m else str(entry.get(":type:", "?"))
    if kind != "Box":
        raise Sb3ZipError(path, f"data: {key} is a {kind} space; uavsim flies models of Box observations and "
                                f"actions only (its env has no other), {TRUSTED_WAY}")
    shape, dtype = entry.get("_shape"), entry.get("dtype")
    if shape is None or "low" not in entry or "high" not in entry:
        raise Sb3ZipError(path, f"data: {key} is stored only as a pickle (an older Stable-Baselines3 wrote it); "
                                "this reader never unpickles: load the model with stable_baselines3 in a Python "
                                "process you trust and save it again (model.save) with a current version")
    if (not isinstance(shape, list) or len(shape) != 1 or not isinstance(shape[0], int) or isinstance(shape[0], bool)
            or not 0 < shape[0] <= 4096):
        raise Sb3ZipError(path, f"data: {key}._shape: expected a flat size [n] with 0 < n <= 4096, got {shape!r}")
    if dtype not in ("float32", "float64"):
        raise Sb3ZipError(path, f"data: {key}.dtype: expected float32 or float64, got {dtype!r}")
    low = _array(path, entry["low"], shape[0], f"{key}.low")
    high = _array(path, entry["high"], shape[0], f"{key}.high")
    if np.isnan(low).any() or np.isnan(high).any() or (low > high).any():
        raise Sb3ZipError(path, f"data: {key}: low and high must be numbers with low <= high")
    return gym.spaces.Box(low.astype(dtype), high.astype(dtype), (shape[0],), np.dtype(dtype))


# ------------------------------------------------------------------------------ the actor
def _activation(path, kwargs: dict[str, Any], default: str):
    from torch import nn

    text = kwargs.get("activation_fn")
    if text is None:
        return getattr(nn, default)
    m = re.fullmatch(r"<class 'torch\.nn\.modules\.activation\.(\w+)'>", str(text))
    if not m or m.group(1) not in _ACTIVATIONS:
        raise Sb3ZipError(path, f"data: policy_kwargs.activation_fn {str(text)[:80]!r} is not a torch.nn activation "
                                f"this reader rebuilds ({', '.join(_ACTIVATIONS)}); {TRUSTED_WAY}")
    return getattr(nn, m.group(1))


def _layers(path, state: dict[str, Any], prefix: str) -> list[tuple[Any, Any]]:
    """The (weight, bias) pairs of the ``nn.Sequential`` saved under ``prefix`` (Linear layers at
    even indices, an activation between them: SB3's ``create_mlp``)."""
    pattern = re.compile(re.escape(prefix) + r"\.(\d+)\.(weight|bias)")
    found: dict[int, set[str]] = {}
    for key in state:
        m = pattern.fullmatch(key)
        if m:
            found.setdefault(int(m.group(1)), set()).add(m.group(2))
    indices = sorted(found)
    if indices != list(range(0, 2 * len(indices), 2)) or any(v != {"weight", "bias"} for v in found.values()):
        raise Sb3ZipError(path, f"policy.pth: {prefix} is not an MLP of Linear layers with activations between "
                                f"them (layers at {indices}); {TRUSTED_WAY}")
    return [(state[f"{prefix}.{i}.weight"], state[f"{prefix}.{i}.bias"]) for i in indices]


def _linear(path, weight, bias, name: str):
    import torch
    from torch import nn

    if weight.ndim != 2 or bias.shape != (weight.shape[0],) or not weight.is_floating_point():
        raise Sb3ZipError(path, f"policy.pth: {name}: weight {tuple(weight.shape)} and bias {tuple(bias.shape)} "
                                "are not a Linear layer's")
    # skip_init: no random initialisation, so loading a model leaves torch's RNG where it was
    layer = torch.nn.utils.skip_init(nn.Linear, weight.shape[1], weight.shape[0], dtype=weight.dtype)
    with torch.no_grad():
        layer.weight.copy_(weight)
        layer.bias.copy_(bias)
    return layer


def _mlp(path, pairs, names, activation, *, last_activation: bool) -> list[Any]:
    modules = []
    for i, ((w, b), name) in enumerate(zip(pairs, names)):
        modules.append(_linear(path, w, b, name))
        if last_activation or i < len(pairs) - 1:
            modules.append(activation())
    return modules


def _expect_keys(path, state: dict[str, Any], allowed: re.Pattern, what: str) -> None:
    extra = sorted(k for k in state if not allowed.fullmatch(k))
    if extra:
        raise Sb3ZipError(path, f"policy.pth holds weights a {what} MlpPolicy has not ({', '.join(extra[:4])}"
                                f"{', ...' if len(extra) > 4 else ''}): a custom network or features extractor; "
                                f"{TRUSTED_WAY}")


def build_actor(path, kind: str, state: dict[str, Any], kwargs: dict[str, Any]):
    """The deterministic actor of an SB3 ``MlpPolicy`` as a plain ``nn.Sequential``: tanh-squashed
    for TD3/SAC (``kind`` "td3", "sac"), the Gaussian's mean for PPO/A2C ("on-policy")."""
    from torch import nn

    extractor = kwargs.get("features_extractor_class")
    if extractor is not None and str(extractor) != _FLATTEN:
        raise Sb3ZipError(path, f"data: policy_kwargs.features_extractor_class is {str(extractor)[:80]}, not "
                                f"SB3's FlattenExtractor; {TRUSTED_WAY}")
    if kind == "td3":
        _expect_keys(path, state, re.compile(r"(actor|actor_target)\.mu\.\d+\.(weight|bias)|critic(_target)?\..*"),
                     "TD3")
        pairs = _layers(path, state, "actor.mu")
        if not pairs:
            raise Sb3ZipError(path, "policy.pth: no actor.mu weights (the TD3 actor)")
        names = [f"actor.mu.{2 * i}" for i in range(len(pairs))]
        modules = _mlp(path, pairs, names, _activation(path, kwargs, "ReLU"), last_activation=False) + [nn.Tanh()]
    elif kind == "sac":
        if kwargs.get("use_sde") is True or "actor.mu.0.weight" in state:
            raise Sb3ZipError(path, f"a SAC model trained with gSDE (use_sde): not rebuilt here; {TRUSTED_WAY}")
        _expect_keys(path, state, re.compile(r"actor\.(latent_pi\.\d+|mu|log_std)\.(weight|bias)|critic(_target)?\..*"),
                     "SAC")
        if "actor.mu.weight" not in state or "actor.mu.bias" not in state:
            raise Sb3ZipError(path, "policy.pth: no actor.mu weights (the SAC actor's mean)")
        pairs = _layers(path, state, "actor.latent_pi")
        names = [f"actor.latent_pi.{2 * i}" for i in range(len(pairs))]
        modules = _mlp(path, pairs, names, _activation(path, kwargs, "ReLU"), last_activation=True)
        modules += [_linear(path, state["actor.mu.weight"], state["actor.mu.bias"], "actor.mu"), nn.Tanh()]
        names.append("actor.mu")
    else:
        if kwargs.get("squash_output") is True:
            raise Sb3ZipError(path, f"an on-policy model with squash_output: not rebuilt here; {TRUSTED_WAY}")
        _expect_keys(path, state, re.compile(r"log_std|(mlp_extractor\.(policy_net|value_net)\.\d+|action_net|value_net)"
                                             r"\.(weight|bias)"), "PPO/A2C")
        if "action_net.weight" not in state or "action_net.bias" not in state:
            raise Sb3ZipError(path, "policy.pth: no action_net weights (the PPO/A2C policy head)")
        pairs = _layers(path, state, "mlp_extractor.policy_net")
        names = [f"mlp_extractor.policy_net.{2 * i}" for i in range(len(pairs))]
        modules = _mlp(path, pairs, names, _activation(path, kwargs, "Tanh"), last_activation=True)
        modules.append(_linear(path, state["action_net.weight"], state["action_net.bias"], "action_net"))
        names.append("action_net")
    linears = [m for m in modules if isinstance(m, nn.Linear)]
    for a, b in zip(linears, linears[1:]):
        if b.in_features != a.out_features:
            raise Sb3ZipError(path, f"policy.pth: layer sizes do not chain ({a.out_features} outputs feed "
                                    f"{b.in_features} inputs)")
    actor = nn.Sequential(*modules).eval().requires_grad_(False)
    for name, value in zip(names, linears):
        if not (bool(value.weight.isfinite().all()) and bool(value.bias.isfinite().all())):
            raise Sb3ZipError(path, f"policy.pth: actor weights {name!r} hold NaN or inf (training diverged?); "
                                    "refusing to use them")
    return actor


class SB3Policy:
    """A Stable-Baselines3 model's deterministic actor, rebuilt in torch: ``policy(obs) -> action``.

    ``obs``: (obs_dim,) -> (act_dim,), or (N, obs_dim) -> (N, act_dim), each row computed alone
    (a row's action never depends on the other rows of the batch, as in a ``predict`` loop).
    Actions are SB3's ``predict(deterministic=True)``: unscaled to the model's action Box (TD3,
    SAC) or clipped to it (PPO, A2C). ``fork_safe`` False: the batched evaluator runs it in its
    own process only (a torch forward in a forked worker can hang).
    """

    fork_safe = False

    def __init__(self, actor: Any, observation_space: Any, action_space: Any, path: str | os.PathLike,
                 algorithm: str, *, squash: bool) -> None:
        self.actor = actor
        self.path = str(path)
        self.algo = f"sb3-{algorithm.lower()}"
        self.observation_space, self.action_space = observation_space, action_space
        self.obs_dim = int(np.prod(observation_space.shape))
        self.act_dim = int(np.prod(action_space.shape))
        self.squash = squash
        self.config: dict[str, Any] = {}
        self.run: dict[str, Any] = {}
        """No training record: the map defaults to ``simple`` unless ``--scenario`` says otherwise."""

    def _one(self, row: np.ndarray) -> np.ndarray:
        import torch

        with torch.inference_mode():
            a = self.actor(torch.as_tensor(row).reshape(1, -1)).numpy().reshape(self.action_space.shape)
        low, high = self.action_space.low, self.action_space.high
        if self.squash:  # SB3's BasePolicy.unscale_action, the same expression
            return low + (0.5 * (a + 1.0) * (high - low))
        return np.clip(a, low, high)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        x = np.asarray(obs, np.float32)
        if x.ndim == 1:
            return self._one(x)
        return np.stack([self._one(row) for row in x])


def load(path: str | os.PathLike) -> SB3Policy:
    """The SB3 model in ``path`` as an ``SB3Policy``, read as data only (see the module doc);
    ``Sb3ZipError`` (a ValueError) naming ``path`` when it cannot be flown, and why."""
    data, raw_policy = _read_zip(path)
    found = pickled_class(data.get("policy_class"))
    kind = _POLICY_CLASSES.get(found) if found else None
    if kind is None:
        what = f"{found[0]}.{found[1]}" if found else "not a plain class reference"
        raise Sb3ZipError(path, f"is a Stable-Baselines3 model zip whose policy class ({what}) is none of the "
                                f"MlpPolicy actors this reader rebuilds (TD3, DDPG, SAC, PPO, A2C); {TRUSTED_WAY}")
    kwargs = data.get("policy_kwargs", {})
    if not isinstance(kwargs, dict):
        raise Sb3ZipError(path, "data: policy_kwargs must be an object")
    if kind == "sac" and data.get("use_sde") is True:
        kwargs = {**kwargs, "use_sde": True}
    observation_space, action_space = _box(path, data, "observation_space"), _box(path, data, "action_space")
    actor = build_actor(path, kind, _read_weights(path, raw_policy), kwargs)
    linears = [m for m in actor if hasattr(m, "in_features")]
    if linears[0].in_features != observation_space.shape[0] or linears[-1].out_features != action_space.shape[0]:
        raise Sb3ZipError(path, f"policy.pth: the actor maps {linears[0].in_features} inputs to "
                                f"{linears[-1].out_features} outputs, its data says observations "
                                f"{observation_space.shape} and actions {action_space.shape}")
    return SB3Policy(actor, observation_space, action_space, path, guess_algorithm(data) or kind.upper(),
                     squash=kind != "on-policy")


def _is_box(space: Any) -> bool:
    return type(space).__name__ == "Box" and hasattr(space, "low") and hasattr(space, "high")


def check_spaces(path: str | os.PathLike, policy: SB3Policy, env) -> None:
    """``ValueError`` naming ``path`` when the model's observation or action space does not fit
    ``env``'s: both must be Boxes of the env's shapes, the action Box with the env's bounds (SB3
    scales its actions to the Box it trained with)."""
    obs_env, act_env = env.observation_space, env.action_space
    obs_m, act_m = policy.observation_space, policy.action_space
    if not _is_box(obs_m) or obs_m.shape != obs_env.shape:
        raise ValueError(f"{path}: the Stable-Baselines3 model takes observations {obs_m}, the env gives "
                         f"{obs_env}: it was trained on another env or another lidar (n_rays); "
                         "test it on the map it trained on")
    if not _is_box(act_m) or act_m.shape != act_env.shape:
        raise ValueError(f"{path}: the Stable-Baselines3 model gives actions {act_m}, the env takes {act_env}")
    if not (np.allclose(act_m.low, act_env.low) and np.allclose(act_m.high, act_env.high)):
        raise ValueError(f"{path}: the Stable-Baselines3 model's actions are scaled to {act_m}, the env takes "
                         f"{act_env}: its actions would mean something else here")
