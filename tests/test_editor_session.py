"""``uavsim edit`` driven without a person: the session's quit guard and saving (no window), and
the real command playing scripted events under SDL's dummy video driver."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from uavsim.app.editor import io
from uavsim.app.editor.edits import Editor
from uavsim.app.editor.fly import Pilot, flight_settings
from uavsim.app.editor.script import ScriptError, parse
from uavsim.app.editor.session import Session, run
from uavsim.app.editor.view import View

ROOT = Path(__file__).resolve().parent.parent
HEADLESS = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY", "SDL_VIDEODRIVER")}
NO_KEYS = frozenset()


def uavsim(*args: str, env: dict | None = None, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "uavsim", *args], env=env or HEADLESS, cwd=ROOT,
                          capture_output=True, text=True, timeout=timeout)


def events_file(tmp_path: Path, events: list[dict]) -> Path:
    path = tmp_path / "events.jsonl"
    path.write_text("\n".join(json.dumps(e) for e in events) + "\n")
    return path


def copy_of(name: str, tmp_path: Path) -> Path:
    dst = tmp_path / f"{name}.json"
    dst.write_bytes((ROOT / "scenarios" / f"{name}.json").read_bytes())
    return dst


def obstacles(path: Path) -> list[tuple]:
    return [(o["x"], o["y"], o["radius"]) for o in json.loads(path.read_text())["obstacles"]]


# ---------------------------------------------------------------------------- the session, no window
def session_on(path: Path) -> Session:
    doc, label = io.load_document(path)
    return Session(doc, Editor(io.state_of(doc)), Pilot("pursuit"), out=path, label=label)


def test_quitting_with_unsaved_changes_asks_then_keeps_them(tmp_path):
    path = copy_of("simple", tmp_path)
    s = session_on(path)
    s.handle(("press", 40, 150, 1))
    s.handle(("release", 40, 150, 1))
    s.handle(("key", "q", NO_KEYS))
    assert s.running and s.quit_armed and "unsaved changes" in s.note
    assert sorted(os.listdir(tmp_path)) == ["simple.json"]  # nothing written yet
    s.handle(("key", "l", NO_KEYS))  # another key: the question is off
    s.handle(("key", "escape", NO_KEYS))
    assert s.running
    s.handle(("quit",))  # closing the window counts as a second q
    assert not s.running
    rec = tmp_path / "simple.json.recovery"
    assert s.recovery == rec and obstacles(rec) == obstacles(path) + [(40, 150, 10)]
    assert path.read_bytes() == (ROOT / "scenarios" / "simple.json").read_bytes()  # the map itself untouched


def test_a_clean_session_quits_at_once_and_saving_clears_the_recovery(tmp_path):
    path = copy_of("simple", tmp_path)
    s = session_on(path)
    s.handle(("key", "q", NO_KEYS))
    assert not s.running and s.recovery is None
    s = session_on(path)
    s.handle(("key", "delete", NO_KEYS))  # nothing selected: nothing happens
    s.handle(("press", 150, 150, 3))  # right click deletes obstacles[1] (150, 150, r 25)
    assert s.dirty and s.keep_unsaved() == tmp_path / "simple.json.recovery"
    s.handle(("key", "s", frozenset({"ctrl"})))
    assert not s.dirty and s.recovery is None and not (tmp_path / "simple.json.recovery").exists()
    assert (150, 150, 25) not in obstacles(path) and len(obstacles(path)) == 6
    assert "saved 6 obstacles" in s.note and "scenario check passes" in s.note


def test_sigterm_mid_session_keeps_the_unsaved_edits(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    path = copy_of("simple", tmp_path)
    s = session_on(path)
    frames = []
    tick = s.tick_flight

    def tick_then_terminate():  # SIGTERM arrives a few frames after the click
        frames.append(1)
        if len(frames) == 8:
            signal.raise_signal(signal.SIGTERM)
        tick()

    s.tick_flight = tick_then_terminate
    events = parse('{"type": "click", "x": 40, "y": 150}\n{"type": "wait", "frames": 1000}', "e")
    before = signal.getsignal(signal.SIGTERM)
    with pytest.raises(SystemExit) as stop:
        run(s, View(300), fps=1000, events=events)
    assert stop.value.code == 128 + signal.SIGTERM and len(frames) == 8
    rec = tmp_path / "simple.json.recovery"
    assert obstacles(rec) == obstacles(path) + [(40, 150, 10)]
    assert f"unsaved changes kept in {rec}" in capsys.readouterr().err
    assert signal.getsignal(signal.SIGTERM) is before  # the editor's handler is gone again


def test_the_recommended_model_flies_with_the_walls_it_trained_with():
    settings, how = flight_settings("mptd3-kT30-walls-simple", {})
    assert settings == {"detect_walls": True, "k_T": 30.0} and "settings it trained with: detect_walls=true" in how
    assert flight_settings("mptd3-simple", {}) == ({}, "")  # trained with the defaults: nothing added
    assert flight_settings("mptd3-kT30-walls-simple", {"detect_walls": False})[0] == {"detect_walls": False, "k_T": 30.0}
    assert flight_settings("pursuit", {}) == ({}, "")


def test_events_files_are_checked_line_by_line():
    events = parse('# a comment\n{"type": "click", "x": 1, "y": 2}\n\n{"type": "key", "key": "Z", "mods": ["ctrl"]}\n', "e")
    assert events == [{"type": "click", "x": 1.0, "y": 2.0, "button": 1},
                      {"type": "key", "key": "z", "mods": ["ctrl"]}]
    for line, message in [('{"type": "clik"}', "e:1: unknown type \"clik\""),
                          ('{"type": "drag", "from": [1, 2]}', "e:1: 'to' must be [x, y]"),
                          ('{"type": "click", "x": "1", "y": 2}', "e:1: 'x' must be a finite number"),
                          ('{"type": "key", "key": "s", "mods": ["alt"]}', "e:1: 'mods' must be a list of ctrl, shift"),
                          ("[1", "e:1: invalid JSON")]:
        with pytest.raises(ScriptError, match=message.replace("[", r"\[")):
            parse(line, "e")


# ---------------------------------------------------------------------------- the real command, dummy driver
def test_scripted_edits_are_saved_as_the_script_says(tmp_path):
    path = copy_of("simple", tmp_path)
    script = events_file(tmp_path, [
        {"type": "click", "x": 40, "y": 150},  # adds obstacles[7] (40, 150, r 10)
        {"type": "drag", "from": [40, 150], "to": [45, 160]},  # moves it to (45, 160)
        {"type": "scroll", "x": 45, "y": 160, "dy": 4},  # radius 14
        {"type": "drag", "from": [150 + 25, 150], "to": [150 + 20, 150]},  # rim of obstacles[1]: radius 20
        {"type": "click", "x": 80, "y": 220},  # selects obstacles[0]
        {"type": "key", "key": "delete"},
        {"type": "key", "key": "z", "mods": ["ctrl"]},
        {"type": "key", "key": "y", "mods": ["ctrl"]},  # deleted again
        {"type": "key", "key": "]"},  # arena 310 x 300
        {"type": "click", "x": 140, "y": 40, "button": 3},  # right click deletes obstacles[4] (140, 40)
    ])
    res = uavsim("edit", str(path), "--events", str(script), "--save", "--fps", "1000")
    assert res.returncode == 0, res.stderr + res.stdout
    assert f"saved -> {path}" in res.stdout and "scenario check: OK" in res.stdout
    expected = [(150, 150, 20), (230, 235, 15), (220, 80, 20), (75, 85, 15), (250, 150, 12), (45, 160, 14)]
    assert obstacles(path) == expected
    assert json.loads(path.read_text())["arena"] == {"width": 310, "height": 300}
    check = uavsim("scenario", "check", str(path))
    assert check.returncode == 0 and check.stdout.startswith(f"OK  {path}"), check.stdout
    assert not list(tmp_path.glob("*.recovery*"))


def test_an_invalid_save_names_the_problem_and_exits_1(tmp_path):
    path = tmp_path / "new.json"
    script = events_file(tmp_path, [{"type": "click", "x": 196, "y": 50}])  # r 10 past the right wall of 200
    res = uavsim("edit", str(path), "--width", "200", "--height", "100", "--events", str(script), "--save",
                 "--fps", "1000")
    assert res.returncode == 1, res.stderr + res.stdout
    message = ("obstacles[0]: circle (x=196, y=50, radius=10) extends past the right wall (x + radius = 206 > "
               "width 200); obstacles must lie fully inside the 200 x 100 arena")
    assert f"scenario check: ERROR {message}" in res.stdout
    check = uavsim("scenario", "check", str(path))
    assert check.returncode == 1 and check.stdout.strip() == f"ERROR {path}: {message}"


def test_unsaved_scripted_edits_go_to_a_recovery_file(tmp_path):
    path = copy_of("complex", tmp_path)
    script = events_file(tmp_path, [{"type": "click", "x": 150, "y": 205}, {"type": "quit"}])
    res = uavsim("edit", str(path), "--events", str(script), "--fps", "1000")
    assert res.returncode == 0, res.stderr
    rec = tmp_path / "complex.json.recovery"
    assert f"unsaved changes kept in {rec}" in res.stdout
    assert obstacles(rec) == obstacles(path) + [(150, 205, 10)]
    assert path.read_bytes() == (ROOT / "scenarios" / "complex.json").read_bytes()


def test_flying_live_then_recording_gives_the_same_flight(tmp_path):
    path = copy_of("simple", tmp_path)
    script = events_file(tmp_path, [{"type": "key", "key": "f"}, {"type": "wait", "frames": 20},
                                    {"type": "key", "key": "g"}])
    res = uavsim("edit", str(path), "--model", "pursuit", "--seed", "3", "--events", str(script), "--fps", "1000",
                 "--gif-dir", str(tmp_path / "gifs"))
    assert res.returncode == 0, res.stderr + res.stdout
    live = [ln for ln in res.stdout.splitlines() if ln.startswith("  flight seed 3 (pursuit): ")]
    assert len(live) == 1, res.stdout
    outcome_steps = live[0].split(": ", 1)[1]  # e.g. "captured after 97 steps"
    gif = tmp_path / "gifs" / "simple-pursuit-seed3.gif"
    assert f"  gif -> {gif} (flight seed 3: {outcome_steps})" in res.stdout
    from PIL import Image

    steps = int(outcome_steps.split(" after ")[1].split()[0])
    with Image.open(gif) as im:
        assert im.n_frames == steps + 1  # the reset frame, then one per step (the last one held)


def test_bad_invocations_are_one_line_errors(tmp_path):
    res = uavsim("edit", str(tmp_path / "m.json"))
    assert res.returncode == 2 and "no display" in res.stderr and "--events FILE.jsonl --save" in res.stderr
    assert "Traceback" not in res.stderr
    bad = events_file(tmp_path, [{"type": "key", "key": "nosuchkey"}])
    res = uavsim("edit", str(tmp_path / "m.json"), "--events", str(bad))
    assert res.returncode == 2 and "unknown key 'nosuchkey'" in res.stderr and "Traceback" not in res.stderr
    res = uavsim("edit", str(ROOT / "scenarios" / "generated-1000.json"), "--events", str(bad))
    assert res.returncode == 2 and "obstacle_generator: the editor edits fixed obstacles" in res.stderr
    assert not (tmp_path / "m.json").exists()


# ---------------------------------------------------------------------------- t: fine-tune on this map
class FakeProcess:
    """What ``tune.launch`` returns, without a process."""

    pid = 4242

    def __init__(self):
        self.code = None

    def poll(self):
        return self.code


@pytest.fixture
def launches(monkeypatch):
    """``tune.launch`` recorded instead of run: (argv, log, the map file's obstacles at that moment)."""
    from uavsim.app.editor import tune

    calls = []

    def launch(argv, log):
        scenario = Path(argv[argv.index("--scenario") + 1])
        calls.append((argv, log, obstacles(scenario)))
        return FakeProcess()

    monkeypatch.setattr(tune, "launch", launch)
    return calls


def fly_to_the_end(s: Session) -> str:
    """One flight with f, its last frame held and gone; its outcome."""
    s.handle(("key", "f", NO_KEYS))
    s.pending, action = None, s.pending
    action()
    while s.live is not None:
        s.tick_flight()
    return s.pilot.flown[-1][1]


def test_a_flight_without_a_capture_offers_t_then_t_saves_the_map_and_launches(tmp_path, monkeypatch, launches,
                                                                               capsys):
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    path = copy_of("simple", tmp_path)
    doc, label = io.load_document(path)
    s = Session(doc, Editor(io.state_of(doc)), Pilot("random", seed=0), out=path, label=label)
    s.runs = tmp_path / "runs"
    s.handle(("press", 40, 150, 1))
    s.handle(("release", 40, 150, 1))  # adds (40, 150, r 10): unsaved
    run(s, View(300), fps=1000, events=parse('{"type": "key", "key": "f"}\n{"type": "wait", "frames": 60}\n'
                                             '{"type": "key", "key": "t"}', "e"))
    assert s.pilot.flown == [(0, "out_of_bounds", 44)]
    out = tmp_path / "runs" / "simple-finetune"
    assert len(launches) == 1
    argv, log, on_disk = launches[0]
    assert argv == ["train", "--init-from", "mptd3-kT30-walls-simple", "--scenario", str(path), "--episodes", "300",
                    "--out", str(out)]  # random has no critics: the recommended agent
    assert log == tmp_path / "runs" / "simple-finetune.log"
    assert on_disk == obstacles(ROOT / "scenarios" / "simple.json") + [(40, 150, 10)]  # saved before the launch
    assert not s.dirty and s.saved == path
    assert s.note.startswith(f"saved {path}; fine-tuning mptd3-kT30-walls-simple on {path} (300 episodes) in the "
                           f"background -> {out}, log {log} (random has no critics to fine-tune); measured so far")
    assert "docs/RESULTS.md, finding 7" in s.note
    err = capsys.readouterr().err
    assert f"uavsim train --resume {out}" in err and f"log: {log}" in err
    assert f"uavsim evaluate {out / 'checkpoint.pt'} --scenario {path}" in err
    assert f"command: uavsim train --init-from mptd3-kT30-walls-simple --scenario {path}" in err
    info = [text for text, _colour in s.scene().info]
    assert info[info.index(f"fine-tune -> {out}: running (pid 4242)") + 1] == f"log: {log}"
    s.handle(("key", "t", NO_KEYS))  # again while it runs: nothing new starts
    s.pending, action = None, s.pending
    action()
    assert len(launches) == 1 and s.note == f"the fine-tune into {out} is running (pid 4242); log {log}"
    from uavsim.app.editor.app import summary

    result = run(s, View(300), fps=1000, events=[])
    text = summary(result, s)
    assert f"  fine-tune mptd3-kT30-walls-simple -> {out}: running (pid 4242)\n" in text
    assert f"    if it stops: uavsim train --resume {out}" in text


def test_the_offer_follows_the_flight_and_the_flown_model_is_the_one_tuned(tmp_path, monkeypatch, launches):
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    path = copy_of("simple", tmp_path)
    s = session_on(path)  # pursuit
    s.runs = tmp_path / "runs"
    s.pilot.next_seed = 1
    assert fly_to_the_end(s) == "captured" and "t fine-tunes" not in s.note and not s.offer_tune
    s.pilot = Pilot("random")
    assert fly_to_the_end(s) == "out_of_bounds" and s.note.endswith("; t fine-tunes an agent on this map")
    assert any(text.startswith("t fine-tunes an agent on this map (300 episodes") and "finding 7" in text
               for text, _colour in s.scene().info)
    s.pilot = Pilot("mptd3-kT30-walls-simple", {"detect_walls": False})  # it ships networks.pt: it is tuned
    s.tune_episodes = 20
    s.fine_tune()
    assert launches[0][0] == ["train", "--init-from", "mptd3-kT30-walls-simple", "--scenario", str(path),
                              "--episodes", "20", "--out", str(tmp_path / "runs" / "simple-finetune"),
                              "--env-kwargs", "detect_walls=false"]
    assert s.note.startswith("fine-tuning mptd3-kT30-walls-simple on ")  # clean map: nothing saved


def test_t_on_a_map_without_a_file_says_to_save_it_first(tmp_path, launches):
    path = tmp_path / "new.json"
    doc = io.new_document(path)
    s = Session(doc, Editor(io.state_of(doc)), Pilot("pursuit"), out=path, label=str(path))
    s.runs = tmp_path / "runs"
    s.handle(("press", 40, 150, 1))
    s.handle(("release", 40, 150, 1))
    s.handle(("key", "t", NO_KEYS))
    s.pending, action = None, s.pending
    action()
    assert s.note == f"{path} is not written yet: Ctrl+S saves it, then t fine-tunes an agent on it"
    assert not launches and os.listdir(tmp_path) == [] and s.dirty


def test_t_never_overwrites_an_existing_run_folder(tmp_path, launches):
    path = copy_of("simple", tmp_path)
    s = session_on(path)
    s.runs = tmp_path / "runs"
    out = tmp_path / "runs" / "simple-finetune"
    out.mkdir(parents=True)
    (out / "metrics.csv").write_text("episode\n")
    s.handle(("press", 40, 150, 1))
    s.handle(("release", 40, 150, 1))
    s.fine_tune()
    assert s.note.startswith(f"{out} already exists: continue that run with uavsim train --resume {out}")
    assert not launches and os.listdir(out) == ["metrics.csv"]
    assert s.dirty and path.read_bytes() == (ROOT / "scenarios" / "simple.json").read_bytes()  # not saved either


def test_t_starts_a_real_fine_tune_that_outlives_the_editor(tmp_path):
    path = copy_of("simple", tmp_path)
    s = session_on(path)
    s.pilot = Pilot("mptd3-kT30-walls-simple")
    s.runs = tmp_path / "runs"
    s.tune_episodes = 1
    s.fine_tune()
    job = s.tunes[0]
    assert os.getsid(job.process.pid) == job.process.pid  # its own session: closing the editor leaves it be
    assert job.process.wait(timeout=120) == 0, job.log.read_text()
    out = tmp_path / "runs" / "simple-finetune"
    assert (out / "checkpoint.pt").is_file() and "done: 1 episodes" in job.log.read_text()
    config = json.loads((out / "config.json").read_text())
    assert config["init_from"]["init_from"] == "mptd3-kT30-walls-simple"
    assert config["env_settings"] == {"detect_walls": True, "k_T": 30.0}
    assert job.state() == f"exited with code 0 (pid {job.process.pid})"


def test_t_fine_tunes_the_measured_agent_when_the_flown_one_uses_the_guide():
    from uavsim.app.editor import tune

    for model in tune.GUIDED:
        source, note = tune.source_for(model)
        assert source == tune.FINETUNE_SOURCE == "mptd3-kT30-walls-simple"
        assert note.startswith(f"{model} flies with the memory guide") and "measured from mptd3-kT30-walls-simple" in note
    assert tune.source_for("mptd3-kT30-walls-simple") == ("mptd3-kT30-walls-simple", "")
