"""Map files for the editor: shipped maps written back byte for byte, edits in the diff-friendly
layout, schema-valid and passing ``uavsim scenario check``; refusals; recovery file names."""
from __future__ import annotations

import difflib
import json
import os
import re
import stat
from pathlib import Path

import pytest

from uavsim.app.cli import main
from uavsim.app.editor import io
from uavsim.app.editor import model as M
from uavsim.scenario import SCHEMA_PATH, ScenarioError, load_scenario

ROOT = Path(__file__).resolve().parent.parent
FIXED_MAPS = sorted(p for p in (ROOT / "scenarios").glob("*.json") if "obstacles" in json.loads(p.read_text()))
OBSTACLE_LINE = re.compile(r'^    \{"x": -?[\d.]+, "y": -?[\d.]+, "radius": [\d.]+\},?$')


def test_there_are_shipped_maps_to_check():
    assert {"simple.json", "complex.json", "simple-kT30-walls.json"} <= {p.name for p in FIXED_MAPS}


@pytest.mark.parametrize("path", FIXED_MAPS, ids=lambda p: p.name)
def test_loading_and_saving_a_shipped_map_without_edits_gives_the_same_file(path, tmp_path):
    doc, label = io.load_document(path)
    state = io.state_of(doc)
    out = tmp_path / path.name
    io.save(out, io.with_state(doc, state))
    assert out.read_bytes() == path.read_bytes()
    assert len(state.obstacles) == len(load_scenario(path).obstacles)


def test_an_edited_map_is_written_diff_friendly_and_passes_scenario_check(tmp_path, capsys):
    src = ROOT / "scenarios" / "simple-kT30-walls.json"  # reward before lidar: the order is kept
    doc, _ = io.load_document(src)
    state = M.add_circle(M.move_circle(io.state_of(doc), 0, 81.5, 219.25, step=0), 40, 150, 12)
    out = tmp_path / "edited.json"
    io.save(out, io.with_state(doc, state))
    text = out.read_text()
    lines = text.splitlines()
    assert lines[1] == '  "$schema": "../uavsim/schemas/scenario.schema.json",'
    rows = [ln for ln in lines if ln.lstrip().startswith('{"x"')]
    assert len(rows) == len(state.obstacles) == 8 and all(OBSTACLE_LINE.match(r) for r in rows)
    assert rows[0] == '    {"x": 81.5, "y": 219.25, "radius": 20},' and rows[-1] == '    {"x": 40, "y": 150, "radius": 12}'
    assert list(json.loads(text)) == list(json.loads(src.read_text()))  # same keys, same order
    # only the edited lines differ from the original
    diff = [d for d in difflib.ndiff(src.read_text().splitlines(), lines) if d[:2] in ("- ", "+ ")]
    assert diff == ['-     {"x": 80, "y": 220, "radius": 20},', '+     {"x": 81.5, "y": 219.25, "radius": 20},',
                    '-     {"x": 250, "y": 150, "radius": 12}', '+     {"x": 250, "y": 150, "radius": 12},',
                    '+     {"x": 40, "y": 150, "radius": 12}']
    assert main(["scenario", "check", str(out)]) == 0
    assert capsys.readouterr().out.startswith(f"OK  {out}")
    assert stat.S_IMODE(os.stat(out).st_mode) == 0o644
    assert [p.name for p in tmp_path.iterdir()] == ["edited.json"]  # no temp file left behind


def test_a_new_map_points_at_the_schema_and_loads(tmp_path):
    path = tmp_path / "sub" / "mine.json"
    doc = io.new_document(path, 400, 250)
    state = M.add_circle(io.state_of(doc), 200, 125, 30)
    io.save(path, io.with_state(doc, state))
    data = json.loads(path.read_text())
    assert list(data) == ["$schema", "name", "description", "arena", "obstacles"] and data["name"] == "mine"
    assert (path.parent / data["$schema"]).resolve() == SCHEMA_PATH.resolve()
    sc = load_scenario(path)
    assert (sc.arena.width, sc.arena.height) == (400, 250) and [(o.x, o.y, o.radius) for o in sc.obstacles] == [(200, 125, 30)]


def test_keys_the_file_lacked_go_to_their_usual_place():
    doc = {"name": "bare", "lidar": {"detect_walls": True}}
    out = io.with_state(doc, M.MapState(300, 200, ((10, 10, 5),)))
    assert list(out) == ["name", "arena", "obstacles", "lidar"]
    assert out["arena"] == {"height": 200} and out["obstacles"] == [{"x": 10, "y": 10, "radius": 5}]
    assert io.with_state(doc, M.MapState()) == doc  # defaults stay implicit
    assert io.dumps({"obstacles": []}) == '{\n  "obstacles": []\n}\n'


def test_maps_the_editor_cannot_edit_are_refused_with_the_path(tmp_path):
    with pytest.raises(ScenarioError, match="obstacle_generator: the editor edits fixed obstacles"):
        io.load_document(ROOT / "scenarios" / "generated-1000.json")
    family = tmp_path / "family.json"
    family.write_text('{"obstacle_layouts": [{"obstacles": [{"x": 50, "y": 50, "radius": 10}]}]}')
    with pytest.raises(ScenarioError, match="obstacle_layouts: "):
        io.load_document(family)
    bad = tmp_path / "bad.json"
    bad.write_text('{"obstacles": [{"x": 1, "y": 2, "radius": -1}]}')
    with pytest.raises(ScenarioError, match=r"bad.json: obstacles\[0\]\.radius: must be > 0, got -1"):
        io.load_document(bad)
    # a map that fails only the load-time checks opens (so it can be mended)
    broken = tmp_path / "broken.json"
    broken.write_text('{"obstacles": [{"x": 299, "y": 2, "radius": 5}]}')
    assert io.state_of(io.load_document(broken)[0]).obstacles == ((299, 2, 5),)


def test_save_refuses_a_schema_invalid_document_and_writes_nothing(tmp_path):
    out = tmp_path / "x.json"
    with pytest.raises(ScenarioError, match="radius"):
        io.save(out, {"obstacles": [{"x": 1, "y": 1, "radius": 0}]})
    assert not out.exists()


def test_recovery_files_never_overwrite_another_sessions(tmp_path):
    path = tmp_path / "m.json"
    first = io.write_recovery(path, {"name": "a"})
    assert first == tmp_path / "m.json.recovery"
    assert io.write_recovery(path, {"name": "b"}, own=first) == first  # this session's own: rewritten
    second = io.write_recovery(path, {"name": "c"})  # another session's is there: a new name
    assert second == tmp_path / "m.json.recovery2"
    assert json.loads(first.read_text()) == {"name": "b"} and json.loads(second.read_text()) == {"name": "c"}
    assert not first.name.endswith(".json")  # never mistaken for a bundled map (scenarios/*.json)
