"""agents.fileio: the one atomic writer."""
import json
import os

import pytest

from agents.fileio import atomic_write, atomic_write_json, atomic_write_text, remove_stale_temp_files


def test_writes_and_replaces(tmp_path):
    p = tmp_path / "sub" / "a.json"
    atomic_write_json(p, {"x": 1})
    assert json.loads(p.read_text()) == {"x": 1} and p.read_text().endswith("\n")
    atomic_write_text(p, "new")
    assert p.read_text() == "new" and os.listdir(p.parent) == ["a.json"]


def test_a_failing_write_leaves_the_old_file_and_no_temp(tmp_path):
    p = tmp_path / "a.txt"
    p.write_text("old")

    def boom(f):
        f.write(b"partial")
        raise RuntimeError("disk gone")

    with pytest.raises(RuntimeError):
        atomic_write(p, boom)
    assert p.read_text() == "old" and sorted(os.listdir(tmp_path)) == ["a.txt"]


def test_fsyncs_file_and_directory(tmp_path, monkeypatch):
    calls = []
    real = os.fsync
    monkeypatch.setattr(os, "fsync", lambda fd: calls.append(fd) or real(fd))
    atomic_write_text(tmp_path / "a", "x")
    assert len(calls) == 2


def test_stale_temp_files_are_removed(tmp_path):
    (tmp_path / ".checkpoint.pt.abc123.tmp").write_bytes(b"half")
    (tmp_path / "keep.tmp").write_text("visible files stay")
    (tmp_path / "metrics.csv").write_text("x")
    removed = remove_stale_temp_files(tmp_path)
    assert [p.name for p in removed] == [".checkpoint.pt.abc123.tmp"]
    assert sorted(os.listdir(tmp_path)) == ["keep.tmp", "metrics.csv"]


def test_json_lists_of_numbers_take_one_line_and_the_data_reads_back_the_same(tmp_path):
    import json

    from agents.fileio import atomic_write_json

    data = {"steps": list(range(1000)), "rates": [0.5, -1e-05, 3], "names": ["a", "b"],
            "text": "a [1,\n 2] inside a string", "nested": [[1, 2], [3]], "empty": []}
    path = tmp_path / "r.json"
    atomic_write_json(path, data)
    text = path.read_text()
    assert json.loads(text) == data
    assert '"steps": [0, 1, 2,' in text and text.count("\n") < 20  # not one line per number
    assert '"names": [\n' in text  # lists of strings keep one item per line
