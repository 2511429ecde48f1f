"""``uavsim export MODEL --onnx actor.onnx --sb3 td3.zip``: a trained agent for use outside uavsim.

The work is ``agents.export`` (``export_onnx``, ``export_sb3``); this command resolves MODEL (a
checkpoint, an actor file or a shipped model's name), gives the SB3 zip the observation space of
the map the agent trained on (so ``TD3.load(zip, env=gym.make("uavsim/Pursuit-v0", ...))``
accepts the env), and checks each file it wrote against the torch actor on observations drawn
from that space: ONNX with onnxruntime (when installed), the zip with ``TD3.load(...).predict``.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

TOLERANCE = 1e-4
"""Largest |action difference| accepted between a written file and the torch actor (float32
rounding of another matmul library is ~1e-6)."""
CHECK_OBSERVATIONS = 256


def register(groups) -> None:
    p = groups.add_parser(
        "export", help="write a trained agent as ONNX or as a Stable-Baselines3 TD3 zip",
        description="Export the deterministic policy of MODEL for use outside uavsim: --onnx writes an ONNX "
                    "model (input 'obs' (batch, obs_dim) float32, output 'action' (batch, 2) in the env's "
                    "units), --sb3 a Stable-Baselines3 TD3 zip (stable_baselines3.TD3.load; from a training "
                    "checkpoint with its critics). Each file is checked against the torch actor.")
    p.add_argument("model", metavar="MODEL",
                   help="checkpoint.pt of a run, an exported actor file, or a shipped model's name (uavsim models)")
    p.add_argument("--onnx", type=Path, default=None, metavar="OUT.onnx", help="write an ONNX model here")
    p.add_argument("--sb3", type=Path, default=None, metavar="OUT.zip", help="write a Stable-Baselines3 TD3 zip here")
    p.add_argument("--scenario", default=None,
                   help="map whose observation space the SB3 zip records (default: the map MODEL trained on)")
    p.set_defaults(func=cmd_export)


def _fail(message: str) -> int:
    print(f"uavsim export: error: {message}", file=sys.stderr)
    return 2


def _env_observation_space(path, policy, scenario):
    """The observation space of the env the policy flies (its training map unless ``scenario``)."""
    from uavsim.app import envs

    choice = envs.choose_env(scenario=scenario, trained=policy.run or {})
    env = envs.make_env(choice)
    try:
        envs.check_policy_fits(path, policy, choice, env, env_given=False)
        return env.observation_space
    finally:
        env.close()


def check_onnx(out: Path, policy, obs: np.ndarray) -> float | None:
    """Max |action difference| of the ONNX file to the torch policy on ``obs``; None without onnxruntime."""
    try:
        import onnxruntime as ort
    except ImportError:
        return None
    session = ort.InferenceSession(str(out), providers=["CPUExecutionProvider"])
    return float(np.abs(session.run(None, {"obs": obs})[0] - policy(obs)).max())


def check_sb3(out: Path, policy, obs: np.ndarray) -> float:
    """Max |action difference| of ``TD3.load(out).predict(obs, deterministic=True)`` to the policy."""
    from stable_baselines3 import TD3

    model = TD3.load(out, device="cpu")
    return float(np.abs(model.predict(obs, deterministic=True)[0] - policy(obs)).max())


def cmd_export(args: argparse.Namespace) -> int:
    if args.onnx is None and args.sb3 is None:
        return _fail("give --onnx OUT.onnx and/or --sb3 OUT.zip")
    for flag, out, suffix in (("--onnx", args.onnx, ".onnx"), ("--sb3", args.sb3, ".zip")):
        if out is not None and out.suffix.lower() != suffix:
            return _fail(f"{flag} must end in {suffix}, got {str(out)!r}")
    try:
        import agents
        from agents import export
    except ImportError as exc:
        return _fail(f"needs torch ({exc}): pip install 'uavsim[train]'")
    from uavsim.app.zoo import catalog
    from uavsim.app.zoo import sb3

    try:
        path = catalog.resolve(args.model)
        if sb3.is_sb3_zip(path):
            return _fail(f"{path}: is already a Stable-Baselines3 model; export takes this project's "
                         "checkpoints and actor files")
        policy = agents.load_policy(path)
        space = _env_observation_space(path, policy, args.scenario)
    except ValueError as exc:
        return _fail(str(exc))
    space.seed(0)
    obs = np.stack([space.sample() for _ in range(CHECK_OBSERVATIONS)]).astype(np.float32)
    written = []
    try:
        if args.onnx is not None:
            export.export_onnx(policy, args.onnx)
            written.append((args.onnx, "ONNX", check_onnx(args.onnx, policy, obs)))
        if args.sb3 is not None:
            export.export_sb3(path, args.sb3, observation_space=space)
            written.append((args.sb3, "Stable-Baselines3 TD3", check_sb3(args.sb3, policy, obs)))
    except (RuntimeError, ValueError, OSError) as exc:
        return _fail(str(exc))
    bad = False
    for out, what, diff in written:
        if diff is None:
            check = "not checked: onnxruntime is not installed (pip install onnxruntime)"
        else:
            check = f"max |action difference| to the torch actor {diff:.1e} on {CHECK_OBSERVATIONS} observations"
            bad |= diff > TOLERANCE
        print(f"{what} -> {out} ({check})")
    if bad:
        print(f"uavsim export: error: an exported file differs from the actor by more than {TOLERANCE}",
              file=sys.stderr)
        return 1
    return 0
