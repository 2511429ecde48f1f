"""The editor's live checks say what ``uavsim scenario check`` says, and mark every bad circle."""
from __future__ import annotations

from pathlib import Path

from uavsim.app.cli import main
from uavsim.app.editor import io
from uavsim.app.editor import model as M
from uavsim.app.editor.checks import validate

ROOT = Path(__file__).resolve().parent.parent


def complex_doc():
    doc, _ = io.load_document(ROOT / "scenarios" / "complex.json")
    return doc


def check_line(path: Path, capsys) -> str:
    """What ``uavsim scenario check`` prints about ``path``, after 'ERROR path: '."""
    main(["scenario", "check", str(path)])
    out = capsys.readouterr().out.strip()
    prefix = f"ERROR {path}: "
    assert out.startswith(prefix), out
    return out[len(prefix):]


def test_a_shipped_map_passes():
    doc = complex_doc()
    report = validate(doc, io.state_of(doc))
    assert report.ok and report.problems == report.warnings == [] and report.marked == {}


def test_the_message_is_scenario_checks_own(tmp_path, capsys):
    doc = complex_doc()
    state = M.add_circle(io.state_of(doc), 295, 150, 12)  # past the right wall
    report = validate(doc, state)
    saved = tmp_path / "m.json"
    io.save(saved, io.with_state(doc, state))
    assert not report.ok
    assert report.error == check_line(saved, capsys)
    assert report.error.startswith("obstacles[20]: circle (x=295, y=150, radius=12) extends past the right wall")
    assert report.problems[0] == report.error and report.marked == {20: "outside"}


def test_every_bad_circle_is_marked_and_named():
    doc = complex_doc()
    s = io.state_of(doc)
    s = M.add_circle(s, 5, 200, 8)  # 20: past the left wall
    s = M.add_circle(s, 150, 297, 6)  # 21: past the top wall
    s = M.add_circle(s, 40, 60, 8)  # 22: overlaps obstacles[0] (40, 45, r 15): d = 15 < 23
    report = validate(doc, s)
    assert report.marked == {20: "outside", 21: "outside", 22: "overlap", 0: "overlap"}
    text = "\n".join(report.problems + report.warnings)
    assert "obstacles[20]: circle (x=5, y=200, radius=8) extends past the left wall (x - radius = -3 < 0)" in text
    assert "obstacles[21]: circle (x=150, y=297, radius=6) extends past the top wall" in text
    assert "obstacles[22]: circle (x=40, y=60, radius=8) overlaps obstacles[0] (x=40, y=45, radius=15) by 8" in text
    assert report.error.startswith("obstacles[20]")  # the loader stops at the first one
    assert len(report.problems) == 2 and len(report.warnings) == 1  # the first outside circle is named once


def test_overlap_alone_is_marked_but_the_map_stays_valid():
    doc = {"obstacles": []}
    s = M.MapState(300, 300, ((100, 100, 20), (130, 100, 20), (200, 200, 10), (220, 200, 10)))
    report = validate(doc, s)
    assert report.ok and report.marked == {0: "overlap", 1: "overlap"}  # 2 and 3 only touch
    assert report.problems == [] and report.warnings == [
        "obstacles[1]: circle (x=130, y=100, radius=20) overlaps obstacles[0] (x=100, y=100, radius=20) by 10"]


def test_a_map_without_room_to_spawn_fails_on_the_obstacles():
    doc = {"obstacles": [], "episode": {"spawn_clearance": 20}}
    s = M.MapState(100, 100, ((50, 50, 40),))  # every point of [20, 80]^2 is within 20 of the circle
    report = validate(doc, s)
    assert not report.ok and report.error.startswith("obstacles: no valid spawn")
    assert report.marked == {}


def test_circle_only_checks_for_drag_frames_skip_the_loader():
    doc = {"obstacles": [], "episode": {"spawn_clearance": 20}}
    s = M.MapState(100, 100, ((50, 50, 40), (150, 50, 5)))
    quick = validate(doc, s, full=False)
    assert quick.ok and quick.marked == {1: "outside"}  # the loader's verdict (no spawn room) is not asked
    assert not validate(doc, s).ok
