"""The editor's loop: inputs (a person's, or a script's) -> the editor, the checks, flights -> a frame.

``Session`` owns the document being edited and everything around the map model: saving, the
quit guard (unsaved edits are saved, or kept in a recovery file, never dropped), the live check,
flying the model and recording its flight, fine-tuning an agent on the map (``tune``). ``run`` is
the frame loop.
"""
from __future__ import annotations

import signal
import sys
from pathlib import Path
from typing import NamedTuple

from . import io, tune
from . import model as M
from .checks import Report, validate
from .edits import Editor
from .fly import Pilot
from .view import BAD_TEXT, OK_TEXT, SELECTED, TEXT, Scene, View

HOLD_SECONDS = 1.0
"""How long a flight's last frame stays before the map is back."""
MAX_PROBLEMS_SHOWN = 8


class Edited(NamedTuple):
    """How an editing session ended."""

    state: M.MapState
    report: Report
    saved: Path | None
    """Where the map was last saved (None: not saved in this session)."""
    recovery: Path | None
    """Where unsaved edits were kept (None: nothing was left unsaved)."""
    frames: int
    flights: list
    """(seed, outcome, steps) of each flight that ended."""
    gifs: list
    tunes: list
    """The ``tune.FineTune`` of each fine-tune started."""


class Session:
    def __init__(self, doc: dict, editor: Editor, pilot: Pilot, *, out: Path, label: str) -> None:
        self.doc = doc
        self.editor = editor
        self.pilot = pilot
        self.out = Path(out)
        self.label = label
        self.saved_state = editor.state
        self.saved: Path | None = None
        self.recovery: Path | None = None
        self.note = ""
        self.running = True
        self.quit_armed = False
        self.show_lidar = True
        self.show_clearance = True
        self.live = None
        self.hold = 0
        self.hold_frames = 30
        self.pending = None
        self._report: tuple | None = None
        self.tolerance = 1.0
        self.flight_size = 600
        self.runs = Path("runs")
        """Where ``t`` puts fine-tune runs (``tune.run_dir``)."""
        self.tune_episodes = tune.EPISODES
        self.tunes: list[tune.FineTune] = []
        self.offer_tune = False
        """The last flight did not capture: the panel offers ``t``."""

    # ------------------------------------------------------------------ state
    @property
    def state(self) -> M.MapState:
        return self.editor.state

    @property
    def dirty(self) -> bool:
        return not M.same(self.state, self.saved_state)

    def document(self) -> dict:
        """The document as it would be saved now."""
        return io.with_state(self.doc, self.state)

    def report(self) -> Report:
        full = not self.editor.dragging
        key = (self.state, full)
        if self._report is None or self._report[0] != key:
            self._report = (key, validate(self.doc, self.state, full=full))
        return self._report[1]

    # ------------------------------------------------------------------ inputs
    def handle(self, inp: tuple) -> None:
        kind = inp[0]
        if kind == "quit":
            self.request_quit()
            return
        if kind == "key" and inp[1] not in ("q", "escape"):
            self.quit_armed = False
        if self.live is not None:
            if kind == "key" and inp[1] in ("f", "q", "escape"):
                self._end_flight("flight stopped")
            elif kind == "key" and inp[1] == "g":
                self.pending = self.record
            elif kind == "key" and inp[1] == "t" and not inp[2]:
                self._end_flight("starting a fine-tune...")
                self.pending = self.fine_tune
            return
        ed = self.editor
        ed.note = ""
        if kind == "key" and ed.pressed and inp[1] not in ("q", "escape"):
            ed.key(inp[1], inp[2])  # mid-drag: no saving or flying until the button is up
        elif kind == "key":
            name, mods = inp[1], inp[2]
            if "ctrl" in mods and name == "s":
                self.save()
            elif name in ("q", "escape") and "ctrl" not in mods:
                self.request_quit()
            elif name == "f" and not mods:
                self.note = f"flying {self.pilot.model}..."
                self.pending = self.fly
            elif name == "g" and not mods:
                self.note = f"recording a flight of {self.pilot.model}..."
                self.pending = self.record
            elif name == "t" and not mods:
                self.note = "starting a fine-tune..."
                self.pending = self.fine_tune
            elif name == "l" and not mods:
                self.show_lidar = not self.show_lidar
            elif name == "c" and not mods:
                self.show_clearance = not self.show_clearance
            else:
                ed.key(name, mods)
        elif kind == "press":
            ed.press(inp[1], inp[2], inp[3], self.tolerance)
        elif kind == "motion":
            ed.motion(inp[1], inp[2])
        elif kind == "release":
            ed.release(inp[1], inp[2], inp[3])
        elif kind == "wheel":
            ed.wheel(inp[1], inp[2], inp[3], self.tolerance, fast=inp[4])
        if ed.note:
            self.note = ed.note

    def request_quit(self) -> None:
        if not self.dirty:
            self.running = False
        elif self.quit_armed:
            self.keep_unsaved()
            self.running = False
        else:
            self.quit_armed = True
            where = io.recovery_path(self.out, self.recovery)
            self.note = (f"unsaved changes: Ctrl+S saves them to {self.out}; q (or closing the window) again quits "
                         f"and keeps them in {where}")

    # ------------------------------------------------------------------ files
    def save(self) -> bool:
        doc = self.document()
        try:
            io.save(self.out, doc)
        except (OSError, ValueError) as exc:
            self.note = f"not saved: {exc}"
            return False
        self.doc, self.saved_state, self.saved = doc, self.state, self.out
        if self.recovery is not None:
            self.recovery.unlink(missing_ok=True)
            self.recovery = None
        report = self.report()
        n = len(self.state.obstacles)
        verdict = "scenario check passes" if report.ok else "scenario check fails (above)"
        self.note = f"saved {n} obstacle{'' if n == 1 else 's'} to {self.out}; {verdict}"
        return True

    def keep_unsaved(self) -> Path | None:
        """Write unsaved edits to the recovery file (once per change); its path, or None."""
        if not self.dirty:
            return None
        self.recovery = io.write_recovery(self.out, self.document(), self.recovery)
        return self.recovery

    # ------------------------------------------------------------------ flights
    def fly(self) -> None:
        report = self.report()
        if not report.ok:
            self.note = f"cannot fly on this map: {report.error}"
            return
        try:
            self.live = self.pilot.fly(self.document(), self.flight_size)
        except (ValueError, OSError) as exc:
            self.note = f"cannot fly {self.pilot.model}: {exc}"
            return
        _settings, how = self.pilot.settings()
        self.note = f"flying {self.pilot.model}{f' ({how})' if how else ''}, seed {self.live.seed}: f or Esc stops"

    def _end_flight(self, note: str) -> None:
        self.live.close()
        self.live, self.hold = None, 0
        self.note = note

    def tick_flight(self) -> None:
        live = self.live
        if live is None:
            return
        if not live.done:
            live.step()
            if live.done:
                self.pilot.flown.append((live.seed, live.outcome, live.steps))
                self.hold = self.hold_frames
                self.offer_tune = live.outcome != "captured"
                self.note = (f"flight seed {live.seed}: {live.outcome} after {live.steps} steps "
                             f"({self.pilot.model}); g records it as a GIF"
                             + ("; t fine-tunes an agent on this map" if self.offer_tune else ""))
        elif self.hold > 0:
            self.hold -= 1
        else:
            self._end_flight(self.note)

    def record(self) -> None:
        report = self.report()
        if not report.ok:
            self.note = f"cannot fly on this map: {report.error}"
            return
        seed = self.live.seed if self.live is not None else self.pilot.last_seed()
        try:
            out, rec = self.pilot.record(self.document(), self.out.name.split(".")[0], seed)
        except (ValueError, OSError) as exc:
            self.note = f"cannot record {self.pilot.model}: {exc}"
            return
        _ep, outcome, steps, _ret = rec.episodes[0]
        self.note = f"recorded the flight of seed {seed} ({outcome} after {steps} steps) -> {out}"

    def fine_tune(self) -> None:
        """``t``: save the map if it has unsaved changes, then start ``uavsim train --init-from`` on it
        in the background (``tune.start``). Nothing happens to a map without a file, one that fails
        its check, or when the run folder exists."""
        if not self.out.exists():
            self.note = f"{self.out} is not written yet: Ctrl+S saves it, then t fine-tunes an agent on it"
            return
        report = self.report()
        if not report.ok:
            self.note = f"cannot fine-tune on this map: {report.error}"
            return
        out = tune.run_dir(self.out, self.runs)
        running = [job for job in self.tunes if job.out == out and job.process.poll() is None]
        if running:
            self.note = f"the fine-tune into {out} is {running[0].state()}; log {running[0].log}"
            return
        if out.exists():
            self.note = tune.exists_note(out)
            return
        saved = ""
        if self.dirty:
            if not self.save():
                return
            saved = f"saved {self.out}; "
        try:
            job, line = tune.start(self.pilot.model, self.out, out, episodes=self.tune_episodes,
                                   env_kwargs=self.pilot.env_kwargs)
        except OSError as exc:
            self.note = f"{saved}could not start the fine-tune: {exc}"
            return
        self.tunes.append(job)
        self.offer_tune = False
        self.note = f"{saved}{line}; {tune.CAVEAT}"
        print(f"uavsim edit: {line}", *(f"  {text}" for text in job.lines()), f"  {tune.CAVEAT}", sep="\n",
              file=sys.stderr)

    # ------------------------------------------------------------------ drawing
    def scene(self) -> Scene:
        s, report = self.state, self.report()
        lidar = self.doc.get("lidar", {}).get("range", 15)
        clearance = self.doc.get("episode", {}).get("spawn_clearance", 5)
        info = [(f"arena {s.width} x {s.height}   {len(s.obstacles)} obstacles", TEXT),
                (f"lidar range {lidar} (cyan, at the pointer); spawn clearance {clearance} (orange)", TEXT)]
        sel = self.editor.selected
        if sel is not None and sel < len(s.obstacles):
            x, y, r = s.obstacles[sel]
            info.append((f"selected obstacles[{sel}]: x={x} y={y} radius={r}", SELECTED))
        info.append((f"model: {self.pilot.model}", TEXT))
        if self.tunes:  # the last one started (one run folder per map)
            job = self.tunes[-1]
            info.append((f"fine-tune -> {job.out}: {job.state()}", TEXT))
            info += [(text, TEXT) for text in job.lines()[1:]]
            info.append((tune.CAVEAT, TEXT))
        elif self.offer_tune:
            info.append((f"t fine-tunes an agent on this map ({self.tune_episodes} episodes, in the background); "
                         f"{tune.CAVEAT}", TEXT))
        if self.live is not None:
            info.append((f"flight seed {self.live.seed}: step {self.live.steps}"
                         + (f", {self.live.outcome}" if self.live.outcome else ""), TEXT))
        info.append(("scenario check: OK" if report.ok else "scenario check: ERROR", OK_TEXT if report.ok else BAD_TEXT))
        shown = report.problems + [f"warning: {w}" for w in report.warnings]
        for problem in shown[:MAX_PROBLEMS_SHOWN]:
            info.append((problem, BAD_TEXT))
        if len(shown) > MAX_PROBLEMS_SHOWN:
            info.append((f"... and {len(shown) - MAX_PROBLEMS_SHOWN} more", BAD_TEXT))
        if shown:
            first = shown[0] + (f" (+{len(shown) - 1} more)" if len(shown) > 1 else "")
            status = [(f"{self.label}: {first}", BAD_TEXT)]
        else:
            status = [(f"{self.label}: scenario check passes", OK_TEXT)]
        status.append((self.note, TEXT))
        title = f"{self.out}{' (unsaved changes)' if self.dirty else ''}"
        frame = self.live.frame if self.live is not None else None
        return Scene(s, self.doc, sel, report.marked, title, info, status, self.show_lidar, self.show_clearance, frame)


def run(session: Session, view: View, *, fps: float = 60.0, events: list | None = None,
        max_frames: int | None = None, screenshot: Path | None = None, save_at_end: bool = False) -> Edited:
    """The frame loop, until the user quits (or the script ends, or ``max_frames``). Unsaved edits
    are kept in a recovery file whatever ends it (an error or SIGTERM included)."""
    pg = view.pg
    clock = pg.time.Clock()
    session.hold_frames = max(1, int(round(HOLD_SECONDS * fps)))
    queue: list = []
    script = list(events) if events is not None else None
    wait = frames = 0
    previous = signal.signal(signal.SIGTERM, _terminate) if _main_thread() else None
    finished = False
    try:
        view.set_arena(session.state.width, session.state.height)
        view.open(f"uavsim edit: {session.out}")
        while session.running:
            if script is not None:
                if wait > 0:
                    wait -= 1
                elif queue:
                    pg.event.post(queue.pop(0))
                elif script:
                    item = script.pop(0)
                    if item["type"] == "wait":
                        wait = item["frames"]
                    else:
                        queue = view.events_for(item)
                        pg.event.post(queue.pop(0))
                elif session.pending is None and session.live is None:
                    break
            session.tolerance = view.tolerance()
            session.flight_size = max(32, view.arena_pixels()[0])
            for inp in view.inputs():
                session.handle(inp)
            session.tick_flight()
            view.draw(session.scene())
            frames += 1
            if session.pending is not None:  # after a frame that says what is about to happen
                action, session.pending = session.pending, None
                action()
            if max_frames is not None and frames >= max_frames:
                break
            clock.tick(fps)
        if save_at_end:
            session.save()
        if screenshot is not None and view.window is not None:
            view.draw(session.scene())
            Path(screenshot).parent.mkdir(parents=True, exist_ok=True)
            view.screenshot(screenshot)
        if session.live is not None:
            session._end_flight(session.note)
        finished = True
    finally:
        if session.dirty:
            kept = session.keep_unsaved()
            if not finished:  # an error or SIGTERM: say where the edits are before it propagates
                print(f"uavsim edit: unsaved changes kept in {kept}", file=sys.stderr)
        view.close()
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
    return Edited(session.state, session.report(), session.saved, session.recovery, frames,
                  list(session.pilot.flown), list(session.pilot.gifs), list(session.tunes))


def _terminate(signum, frame):
    raise SystemExit(128 + signum)


def _main_thread() -> bool:
    import threading

    return threading.current_thread() is threading.main_thread()
