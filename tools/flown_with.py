"""A shipped agent flown with a sensor it did not train with, as a model of its own.

The memory guide (docs/MODEL.md, "The memory guide") can be put in front of an agent trained
without it: the agent reads the waypoint where it read the evader. Flown that way,
``mptd3-kT30-walls-simple`` catches more on dense maps it never saw (RESULTS finding 6). This
script writes such a model: the same actor and networks files, with ``flown_with`` added to the
run record they carry, which every command applies as it applies a training map's own sensor
(``uavsim.app.envs.FLOWN_WITH``). The weights are copied unchanged.

    python tools/flown_with.py mptd3-kT30-walls-simple models/mptd3-kT30-walls-guided --guide '{}'

The model card is written by hand (it states what was measured).
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def main(argv: list[str] | None = None) -> int:
    from agents.checkpoint import _write_torch, read_file
    from uavsim.app.envs import FLOWN_WITH
    from uavsim.app.zoo.catalog import find
    from uavsim.scenario.overrides import apply_overrides

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("model", help="a shipped model name or its folder")
    ap.add_argument("out", type=Path, help="the new model's folder")
    ap.add_argument("--guide", required=True, help="the guide section as JSON, e.g. '{}' (the defaults)")
    args = ap.parse_args(argv)
    try:
        guide = json.loads(args.guide)
    except json.JSONDecodeError as exc:
        ap.error(f"--guide: not JSON ({exc})")
    apply_overrides({}, {"guide": guide})  # a bad guide fails here, naming the field
    source = Path(args.model) if Path(args.model).is_dir() else find(args.model)
    if source is None:
        raise SystemExit(f"{args.model}: no such model (see uavsim models)")
    source = source if source.is_dir() else source.parent
    args.out.mkdir(parents=True, exist_ok=True)
    written = []
    for name in ("actor.pt", "networks.pt"):
        path = source / name
        if not path.is_file():
            continue
        data = read_file(path)
        run = dict(data.get("run") or {})
        run["flown_with"] = {**(run.get("flown_with") or {}), "guide": guide}
        assert set(run["flown_with"]) <= set(FLOWN_WITH)
        _write_torch(args.out / name, {**data, "run": run})
        written.append(str(args.out / name))
    if not written:
        raise SystemExit(f"{source}: no actor.pt or networks.pt")
    print("written " + ", ".join(written))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
