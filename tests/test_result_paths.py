"""Committed result files name no machine's folders: paths are relative to the run folder or the
checkout, so the files read the same on every clone."""
from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
RESULT_FOLDERS = ("docs/results", "runs", "models", "scenarios")
SUFFIXES = (".json", ".csv", ".md", ".yaml", ".yml")
ABSOLUTE = re.compile(r"/root/|/home/|/tmp/|/work/|/Users/|[A-Za-z]:\\\\|[A-Za-z]:\\(?![\\\"nrtbfu/])|file://")
"""A POSIX home, scratch or work folder, a Windows drive (as JSON escapes it, or raw), a file URL."""


def _tracked() -> list[str]:
    try:
        out = subprocess.run(["git", "ls-files", "--", *RESULT_FOLDERS], cwd=ROOT, capture_output=True,
                             text=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("not a git checkout")
    return [p for p in out.splitlines() if p.endswith(SUFFIXES)]


def test_the_pattern_catches_what_it_is_for():
    caught = ['"checkpoint": "/root/study/td3-s0/checkpoint.pt"', '"merge": "/work/coord/x.json"',
              '"out": "C:\\\\Users\\\\me\\\\runs"', "file:///srv/x.json", "/home/me/runs", "/tmp/x"]
    kept = ['"checkpoint": "checkpoint.pt"', '"checkpoint": "runs/repro/td3-s0/checkpoint.pt"',
            '"line": "a\\nb"', "docs/results/density/benchmark.json", "rate 0.9 / work"]
    assert all(ABSOLUTE.search(s) for s in caught)
    assert not any(ABSOLUTE.search(s) for s in kept)


def test_no_tracked_result_file_holds_an_absolute_path():
    files = _tracked()
    assert any(p.startswith("runs/sweeps/") and "/eval-" in p for p in files)  # the study's trials are checked
    found = []
    for rel in files:
        path = ROOT / rel
        if not path.is_file():  # deleted in the work tree, not yet committed
            continue
        for n, line in enumerate(path.read_text(encoding="utf-8", errors="replace").splitlines(), 1):
            m = ABSOLUTE.search(line)
            if m:
                found.append(f"{rel}:{n}: {line.strip()[:120]}")
    assert not found, "absolute paths in committed result files:\n" + "\n".join(found[:20])


def test_maps_benchmark_records_command_line_paths_portably(tmp_path, monkeypatch):
    from uavsim.app.density.flying import portable_argument

    monkeypatch.chdir(ROOT)
    assert portable_argument("runs/repro/x/checkpoint.pt") == "runs/repro/x/checkpoint.pt"  # as given
    assert portable_argument(str(ROOT / "docs" / "results" / "density")) == "docs/results/density"
    outside = tmp_path / "scratch" / "benchmark.json"
    assert portable_argument(str(outside)) == "benchmark.json"  # a scratch file elsewhere: its name
    assert portable_argument(None) is None and portable_argument(50) == 50
