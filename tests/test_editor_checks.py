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


# ---------------------------------------------------------------------------- one set of checks
def cli_findings(path: Path, capsys) -> tuple[int, list[tuple[str, str]]]:
    """``uavsim scenario check PATH``'s exit status and its findings as (severity, message)."""
    rc = main(["scenario", "check", str(path)])
    lines = capsys.readouterr().out.splitlines()
    found = []
    head = lines[0]
    if head.startswith(f"ERROR {path}: "):
        found.append(("error", head[len(f"ERROR {path}: "):]))
    else:
        assert head.startswith(f"OK  {path} ("), head
    for line in lines[1:]:
        word, _, message = line.strip().partition(": ")
        found.append(({"also": "error", "warning": "warning"}[word], message))
    return rc, found


def editor_findings(report) -> list[tuple[str, str]]:
    return [("error", m) for m in report.problems] + [("warning", m) for m in report.warnings]


# thirteen circles in a 300 x 300 arena; obstacles[12] overlaps obstacles[10]: centres 15 apart,
# radii 10 + 8 = 18, so by 3 (worked out by hand, not by the code under test)
OVERLAPPING = [(30 + 20 * k, 250, 5) for k in range(10)] + [(100, 100, 10), (200, 200, 10), (115, 100, 8)]


def test_an_overlap_is_the_same_warning_from_the_command_and_the_editor(tmp_path, capsys):
    doc = {"name": "overlap", "obstacles": [{"x": x, "y": y, "radius": r} for x, y, r in OVERLAPPING]}
    path = tmp_path / "overlap.json"
    io.save(path, doc)
    rc, said = cli_findings(path, capsys)
    report = validate(doc, io.state_of(doc))
    expected = ("warning", "obstacles[12]: circle (x=115, y=100, radius=8) overlaps obstacles[10] "
                           "(x=100, y=100, radius=10) by 3")
    assert rc == 0 and said == [expected]  # allowed: the map passes, with the warning
    assert report.ok and editor_findings(report) == said
    assert report.marked == {10: "overlap", 12: "overlap"}


def test_errors_and_warnings_match_between_the_command_and_the_editor(tmp_path, capsys):
    circles = OVERLAPPING + [(295, 150, 12), (5, 200, 8), (150, 297, 6)]  # 13-15 past the right/left/top walls
    doc = {"name": "bad", "obstacles": [{"x": x, "y": y, "radius": r} for x, y, r in circles]}
    path = tmp_path / "bad.json"
    io.save(path, doc)
    rc, said = cli_findings(path, capsys)
    report = validate(doc, io.state_of(doc))
    assert rc == 1 and not report.ok
    assert editor_findings(report) == said
    assert [s for s, _ in said] == ["error"] * 3 + ["warning"]
    assert [m.split(":")[0] for _, m in said] == ["obstacles[13]", "obstacles[14]", "obstacles[15]", "obstacles[12]"]
    assert "extends past the left wall (x - radius = -3 < 0)" in said[1][1]
    assert report.marked == {13: "outside", 14: "outside", 15: "outside", 10: "overlap", 12: "overlap"}


def test_a_generated_layout_overlaps_on_purpose_and_is_not_warned_about(capsys):
    from uavsim.scenario import load_scenario
    from uavsim.scenario.mapcheck import check_map, circle_findings

    s = load_scenario("generated-1000")  # allow_overlap true: its drawn circles overlap by design
    assert s.generator.allow_overlap
    drawn = [(o.x, o.y, o.radius) for o in s.obstacles]
    assert sum(f.kind == "overlap" for f in circle_findings(drawn, s.arena)) > 100
    assert check_map("generated-1000", episodes=0).findings == ()
    assert main(["scenario", "check", "--episodes", "0", "generated-1000"]) == 0
    assert capsys.readouterr().out == "OK  generated-1000 (generated-1000: 1000 obstacles)\n"


def test_the_editor_and_the_command_sample_as_many_resets():
    from uavsim.app.cli import build_parser
    from uavsim.app.editor import checks as editor_checks
    from uavsim.scenario import mapcheck

    default = build_parser().parse_args(["scenario", "check", "simple"]).episodes
    assert default == editor_checks.CHECK_EPISODES == mapcheck.CHECK_EPISODES == 200
