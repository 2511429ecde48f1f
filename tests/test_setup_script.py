"""``tools/setup.sh``: quiet when it works, and when a step fails it stops there and shows why.

Each case runs a copy of the script in a throwaway tree whose ``.venv/bin/python`` is a fake: it
records its arguments, plays pip (noise on both streams, then success or pip's own error text)
and runs the script's final import check on the real interpreter against stand-in ``uavsim`` and
``torch`` modules. So nothing is installed and the real .venv is never touched.
"""
from __future__ import annotations

import os
import shutil
import stat
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
pytestmark = pytest.mark.skipif(shutil.which("bash") is None, reason="tools/setup.sh is a bash script")

FAKE_PYTHON = """#!/usr/bin/env bash
echo "$*" >> "$FAKE_CALLS"
if [ "$1" = "-m" ] && [ "$2" = "pip" ]; then
  echo "Collecting numpy (pip's progress, which a working setup does not show)"
  echo "WARNING: pip's chatter on stderr" >&2
  if [ -n "${FAKE_PIP_ERROR:-}" ]; then
    echo "$FAKE_PIP_ERROR" >&2
    exit 1
  fi
  exit 0
fi
if [ "$1" = "-c" ]; then
  exec "$REAL_PYTHON" -S "$@"  # -S: only the stand-in modules on PYTHONPATH are importable
fi
echo "fake python: unexpected arguments: $*" >&2
exit 99
"""

PIP_ERROR = ("ERROR: Could not find a version that satisfies the requirement torch==0.0.0 (from versions: none)\n"
             "ERROR: No matching distribution found for torch==0.0.0")


def executable(path: Path, text: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    path.chmod(path.stat().st_mode | stat.S_IXUSR)
    return path


@pytest.fixture
def tree(tmp_path):
    """A throwaway checkout: the real setup.sh, a constraints file, a fake .venv and stand-in modules."""
    repo = tmp_path / "repo"
    (repo / "tools").mkdir(parents=True)
    shutil.copy(ROOT / "tools" / "setup.sh", repo / "tools" / "setup.sh")
    (repo / "constraints.txt").write_text("numpy==2.4.6\n")
    executable(repo / ".venv" / "bin" / "python", FAKE_PYTHON)
    mods = tmp_path / "mods"
    (mods / "uavsim").mkdir(parents=True)
    (mods / "uavsim" / "__init__.py").write_text("")
    (mods / "torch.py").write_text("__version__ = '0.0-fake'\n")
    (tmp_path / "tmp").mkdir()
    return repo


def setup_sh(repo: Path, *args: str, **env: str) -> subprocess.CompletedProcess:
    base = repo.parent
    full = dict(os.environ, FAKE_CALLS=str(base / "calls.txt"), REAL_PYTHON=sys.executable,
                PYTHONPATH=str(base / "mods"), TMPDIR=str(base / "tmp"), **env)
    return subprocess.run(["bash", str(repo / "tools" / "setup.sh"), *args], env=full, capture_output=True,
                          text=True, timeout=60)


def calls(repo: Path) -> list[str]:
    return (repo.parent / "calls.txt").read_text().splitlines()


@pytest.mark.parametrize("arg,extra", [((), ".[all]"), (("dev",), ".[dev]")])
def test_a_working_setup_prints_one_ready_line(tree, arg, extra):
    res = setup_sh(tree, *arg)
    assert res.returncode == 0, res.stderr
    assert res.stdout == "uavsim ready (torch 0.0-fake)\n" and res.stderr == ""  # pip's chatter hidden
    assert calls(tree)[0] == f"-m pip install --disable-pip-version-check -c constraints.txt -e {extra}"
    assert list((tree.parent / "tmp").iterdir()) == []  # its log is removed


def test_a_failing_pip_stops_the_script_and_shows_pips_error(tree):
    res = setup_sh(tree, "dev", FAKE_PIP_ERROR=PIP_ERROR)
    assert res.returncode == 1  # pip's own exit status
    assert "uavsim ready" not in res.stdout
    err = res.stderr
    assert "tools/setup.sh: this step failed (exit status 1)" in err
    assert ".venv/bin/python -m pip install --disable-pip-version-check -c constraints.txt -e .[dev]" in err
    assert "ERROR: No matching distribution found for torch==0.0.0" in err
    assert len(calls(tree)) == 1  # stopped: the import check never ran
    (log,) = (tree.parent / "tmp").iterdir()  # kept, and named, for the whole story
    assert f"the whole output: {log}" in err and "Collecting numpy" in log.read_text()


def test_an_interpreter_that_cannot_make_the_venv_is_shown(tree):
    shutil.rmtree(tree / ".venv")
    broken = executable(tree.parent / "bin" / "python3.99",
                        '#!/bin/sh\necho "Error: ensurepip is not available (install python3-venv)" >&2\nexit 3\n')
    res = setup_sh(tree, PYTHON=str(broken))
    assert res.returncode == 3 and res.stdout == ""
    assert f"  {broken} -m venv .venv" in res.stderr
    assert "ensurepip is not available" in res.stderr


def test_an_install_that_does_not_import_is_shown(tree):
    (tree.parent / "mods" / "torch.py").unlink()
    res = setup_sh(tree)
    assert res.returncode == 1 and "uavsim ready" not in res.stdout
    assert "ModuleNotFoundError: No module named 'torch'" in res.stderr
    assert "import uavsim, torch" in res.stderr


def test_an_unknown_argument_is_refused(tree):
    res = setup_sh(tree, "devel")
    assert res.returncode == 2 and "unknown argument 'devel'" in res.stderr and "[dev]" in res.stderr
    assert not (tree.parent / "calls.txt").exists()  # nothing ran
