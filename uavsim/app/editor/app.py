"""The editor as one call (``uavsim edit``): open a map file, or start a new one, put the editor,
the window and the pilot together, run the session, and say how it ended.
"""
from __future__ import annotations

import sys
from pathlib import Path
from typing import Any


def edit(path: Path, *, model: str | None = None, width: float = 300.0, height: float = 300.0,
         radius: float = 10.0, snap: float = 1.0, out: Path | None = None, size: int = 640, fps: float = 60.0,
         seed: int = 0, gif_dir: Path = Path("results"), env_kwargs: dict[str, Any] | None = None,
         events: Path | None = None, max_frames: int | None = None, screenshot: Path | None = None,
         save: bool = False):
    """Edit the map at ``path`` (a new one when it does not exist) in a window, or play the
    ``events`` script; -> (``session.Edited``, the session). ``ValueError`` or ``OSError`` when the
    map, the script or the window cannot be had."""
    from uavsim.app.editor import io, script
    from uavsim.app.editor.edits import Editor
    from uavsim.app.editor.fly import DEFAULT_MODEL, Pilot
    from uavsim.app.editor.session import Session, run
    from uavsim.app.editor.view import View

    if path.exists():
        doc, label = io.load_document(path)
    elif path.suffix != ".json":
        raise ValueError(f"{path}: no such file (a new map's name must end in .json)")
    else:
        doc, label = io.new_document(path, width, height), str(path)
        print(f"{path}: a new map ({width:g} x {height:g}); it is written when you save", file=sys.stderr)
    out = out or path
    recovery = io.recovery_path(out)
    if recovery.exists():
        print(f"uavsim edit: note: {recovery} holds unsaved edits of an editing session that was stopped "
              f"(open it with: uavsim edit {recovery} --out {out})", file=sys.stderr)
    script_events = script.read(events) if events is not None else None
    editor = Editor(io.state_of(doc), snap=snap, new_radius=radius)
    view = View(size)
    if script_events is not None:
        view.pg.display.init()  # key names are known once the display is up
        script.check_keys(script_events, view.pg.key.key_code)
    pilot = Pilot(model or DEFAULT_MODEL, env_kwargs or {}, seed=seed, gif_dir=gif_dir)
    session = Session(doc, editor, pilot, out=out, label=str(out))
    try:
        result = run(session, view, fps=fps, events=script_events, max_frames=max_frames,
                     screenshot=screenshot, save_at_end=save)
    except Exception as exc:  # pygame could not open the window, say
        import pygame

        if isinstance(exc, pygame.error):
            raise OSError(f"could not open a window: {exc}") from None
        raise
    return result, session


def summary(result, session, screenshot: Path | None = None) -> str:
    """How an editing session ended, in lines: the map, each flight, GIF and fine-tune, what was
    saved or kept, and the map's check (its verdict, further problems, warnings)."""
    state = result.state
    lines = [f"edited {session.out}: {len(state.obstacles)} obstacles in a {state.width} x {state.height} arena, "
             f"{result.frames} frames"]
    for seed, outcome, steps in result.flights:
        lines.append(f"  flight seed {seed} ({session.pilot.model}): {outcome} after {steps} steps")
    for gif, seed, outcome, steps in result.gifs:
        lines.append(f"  gif -> {gif} (flight seed {seed}: {outcome} after {steps} steps)")
    for job in result.tunes:
        lines.append(f"  fine-tune {job.source} -> {job.out}: {job.state()}")
        lines += [f"    {text}" for text in job.lines()]
    if result.saved is not None:
        lines.append(f"saved -> {result.saved}")
    if result.recovery is not None:
        lines.append(f"unsaved changes kept in {result.recovery} (open it with: uavsim edit {result.recovery} "
                     f"--out {session.out})")
    if screenshot is not None:
        lines.append(f"screenshot -> {screenshot}")
    verdict = "OK" if result.report.ok else f"ERROR {result.report.error}"
    lines.append(f"scenario check: {verdict}")
    lines += [f"  also: {problem}" for problem in result.report.problems[1:]]
    lines += [f"  warning: {warning}" for warning in result.report.warnings]
    return "".join(line + "\n" for line in lines)
