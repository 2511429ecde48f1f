"""``uavsim edit MAP.json``: draw and check a map in a pygame window, fly a model on it.

The editor itself is the ``uavsim.app.editor`` package (model, edits, checks, io: plain
functions without a window; view and session: pygame; app: the whole run, which this command
calls). ``--events FILE.jsonl`` scripts a run (then without a display it uses SDL's dummy
driver); ``--save`` saves when it ends.
"""
from __future__ import annotations

import argparse
import os
from pathlib import Path

from uavsim.app.commands import fail
from uavsim.app.envs import kwargs as envkw
from uavsim.app.recording.live import no_display_reason

MOUSE_AND_KEYS = (
    "Mouse: click on empty arena adds a circle (radius --radius, then the last one set); click a circle "
    "to select it; drag it to move it; drag its rim, or scroll over it, to resize it (shift: 5x); "
    "right-click deletes it. Keys: Delete/Backspace deletes the selected circle, arrows nudge it "
    "(shift: 10x), Tab selects the next one; Ctrl+Z undoes, Ctrl+Y or Ctrl+Shift+Z redoes; [ and ] "
    "shrink and grow the arena's width by 10, - and = its height; l shows or hides the lidar range "
    "(to scale, around the pointer), c the no-spawn zones (spawn_clearance from walls and circles); "
    "f flies the model on the map in the window (f or Esc stops it), g records that flight as a GIF "
    "(same seed: the same flight) under --gif-dir; t saves the map and fine-tunes an agent on it in the "
    "background (uavsim train --init-from, into runs/MAP-finetune; see docs/EDITOR.md); Ctrl+S saves; "
    "q or Esc quits (with unsaved changes it asks first, and a second q keeps them in MAP.json.recovery)."
)


def register(groups) -> None:
    p = groups.add_parser(
        "edit",
        help="draw a map in a window: add, move, resize circles; live checks; fly a model on it",
        description="Edit a map file (or start a new one) in a pygame window. Circles that leave the "
        "arena or overlap another are red and named in the status line, with the messages of "
        "'uavsim scenario check'. Saving writes the shipped maps' JSON layout ($schema line, one "
        "obstacle per line, key order kept) atomically. " + MOUSE_AND_KEYS,
        epilog="Scripted runs (tests, demos): --events FILE.jsonl plays input events, one JSON object "
        'a line, in world units: {"type": "click", "x": 100, "y": 150}, {"type": "drag", "from": [x, y], '
        '"to": [x, y]}, {"type": "scroll", "x": .., "y": .., "dy": 1}, {"type": "key", "key": "z", '
        '"mods": ["ctrl"]}, {"type": "wait", "frames": 30}, {"type": "quit"}; see docs/EDITOR.md.',
    )
    p.add_argument("map", metavar="MAP.json", type=Path, help="the map to edit; a new file when it does not exist")
    p.add_argument("--model", default=None, metavar="NAME",
                   help="what f flies: a shipped model's name (uavsim models), a policy file, or random|pursuit "
                        "(default: the recommended mptd3-kT30-walls-simple); a model flies with the lidar and reward it "
                        "trained with unless --env-kwargs sets them")
    p.add_argument("--width", type=float, default=300.0, help="a new map's arena width (default 300)")
    p.add_argument("--height", type=float, default=300.0, help="a new map's arena height (default 300)")
    p.add_argument("--radius", type=float, default=10.0, help="radius of the first circle added (default 10)")
    p.add_argument("--snap", type=float, default=1.0,
                   help="positions and radii snap to multiples of this (default 1; 0: no snapping)")
    p.add_argument("--out", type=Path, default=None, help="save to this file instead of MAP.json")
    p.add_argument("--size", type=int, default=640, help="the arena's longer side in pixels (default 640)")
    p.add_argument("--fps", type=float, default=60.0, help="frames per second (default 60; a flight steps once a frame)")
    p.add_argument("--seed", type=int, default=0, help="seed of the first flight; each next flight adds 1 (default 0)")
    p.add_argument("--gif-dir", type=Path, default=Path("results"), help="where g writes GIFs (default results/)")
    envkw.add_argument(p)
    p.add_argument("--events", type=Path, default=None, metavar="FILE.jsonl",
                   help="play these input events, then stop (no display needed: SDL's dummy driver)")
    p.add_argument("--save", action="store_true", help="save when the run ends (with --events: exit 1 if the "
                   "saved map fails 'uavsim scenario check')")
    p.add_argument("--max-frames", type=int, default=None, metavar="N", help="stop after N frames")
    p.add_argument("--screenshot", type=Path, default=None, metavar="FILE.png",
                   help="save the window's last picture to FILE.png when editing ends")
    p.set_defaults(func=cmd_edit)


def cmd_edit(args: argparse.Namespace) -> int:
    reason = no_display_reason()
    if reason is not None and args.events is None:
        return fail("edit", f"{reason}; to edit without a window, script the edits: uavsim edit MAP.json --events "
                     "FILE.jsonl --save (see uavsim edit --help)")
    if args.events is not None and reason is not None and os.environ.get("SDL_VIDEODRIVER", "") == "":
        os.environ["SDL_VIDEODRIVER"] = "dummy"  # a scripted run needs no screen
    if args.max_frames is not None and args.max_frames < 1:
        return fail("edit", f"--max-frames must be >= 1, got {args.max_frames}")
    if not args.fps > 0:
        return fail("edit", f"--fps must be > 0, got {args.fps}")
    if args.screenshot is not None and args.screenshot.suffix.lower() not in (".png", ".bmp", ".jpg", ".jpeg", ".tga"):
        return fail("edit", f"--screenshot must end in .png, got {str(args.screenshot)!r}")
    from uavsim.app.editor.app import edit, summary

    try:
        result, session = edit(args.map, model=args.model, width=args.width, height=args.height, radius=args.radius,
                               snap=args.snap, out=args.out, size=args.size, fps=args.fps, seed=args.seed,
                               gif_dir=args.gif_dir, env_kwargs=envkw.parse(args.env_kwargs), events=args.events,
                               max_frames=args.max_frames, screenshot=args.screenshot, save=args.save)
    except (ValueError, OSError) as exc:
        return fail("edit", str(exc))
    print(summary(result, session, args.screenshot), end="")
    return 1 if (args.save and not result.report.ok) else 0
