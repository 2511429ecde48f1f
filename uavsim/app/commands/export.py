"""``uavsim export MODEL --onnx actor.onnx --sb3 td3.zip``: a trained agent for use outside uavsim.

The work, and the check of each written file against the torch actor, is
``uavsim.app.zoo.export``; torch is imported only when the command runs.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from uavsim.app.commands import fail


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


def cmd_export(args: argparse.Namespace) -> int:
    if args.onnx is None and args.sb3 is None:
        return fail("export", "give --onnx OUT.onnx and/or --sb3 OUT.zip")
    for flag, out, suffix in (("--onnx", args.onnx, ".onnx"), ("--sb3", args.sb3, ".zip")):
        if out is not None and out.suffix.lower() != suffix:
            return fail("export", f"{flag} must end in {suffix}, got {str(out)!r}")
    try:
        from uavsim.app.zoo import export
    except ImportError as exc:
        return fail("export", f"needs torch ({exc}): pip install 'uavsim[train]'")
    try:
        source = export.load_exportable(args.model, args.scenario)
    except ValueError as exc:
        return fail("export", str(exc))
    try:
        written = export.export_files(source, onnx=args.onnx, sb3=args.sb3)
    except (RuntimeError, ValueError, OSError) as exc:
        return fail("export", str(exc))
    bad = False
    for out, what, diff in written:
        if diff is None:
            check = "not checked: onnxruntime is not installed (pip install onnxruntime)"
        else:
            check = (f"max |action difference| to the torch actor {diff:.1e} on {export.CHECK_OBSERVATIONS} "
                     "observations")
            bad |= diff > export.TOLERANCE
        print(f"{what} -> {out} ({check})")
    if bad:
        print(f"uavsim export: error: an exported file differs from the actor by more than {export.TOLERANCE}",
              file=sys.stderr)
        return 1
    return 0
