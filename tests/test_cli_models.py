"""Shipped agents by name (issue 13): ``uavsim models``, ``uavsim evaluate NAME``,
``uavsim record NAME``, ``uavsim.app.models.load_policy(NAME)``, "did you mean"."""
from __future__ import annotations

import json
import re
import shutil

import pytest

from uavsim.app import models
from uavsim.app.cli import main

pytest.importorskip("torch")


def test_models_lists_every_shipped_agent_with_its_card(capsys):
    assert main(["models"]) == 0
    out = capsys.readouterr().out
    for name in ("mptd3-simple", "td3-simple", "mptd3-kT30-walls-simple"):
        line = next(ln for ln in out.splitlines() if ln.startswith(name + ":"))
        assert "success:" in line and "%" in line and "scenarios/" in line
    walls = next(ln for ln in out.splitlines() if ln.startswith("mptd3-kT30-walls-simple:"))
    assert re.search(r"simple-walls \d+\.\d%", walls) and "recommended for maps you draw" in walls
    paper = next(ln for ln in out.splitlines() if ln.startswith("mptd3-simple:"))
    assert "the paper's setting" in paper
    assert "Recommended for maps you draw: mptd3-kT30-walls-simple" in out


def test_evaluate_by_name(tmp_path, capsys):
    out = tmp_path / "r.json"
    assert main(["evaluate", "mptd3-simple", "--episodes", "2", "--out", str(out), "--sequential"]) == 0
    meta = json.loads(out.read_text())["meta"]
    assert meta["checkpoint"].endswith("models/mptd3-simple/actor.pt")
    assert meta["algo"] == "mptd3"


def test_record_by_name(tmp_path, capsys):
    gif = tmp_path / "w.gif"
    assert main(["record", "mptd3-kT30-walls-simple", "--out", str(gif), "--max-steps", "5", "--size", "120"]) == 0
    assert gif.stat().st_size > 0
    assert "mptd3-kT30-walls-simple" in capsys.readouterr().out


def test_load_policy_by_name():
    policy = models.load_policy("mptd3-simple")
    assert policy.algo == "mptd3"


@pytest.mark.parametrize("argv", [["evaluate", "mptd3-simpel", "--episodes", "1"],
                                  ["record", "mptd3-simpel", "--out", "x.gif"]])
def test_unknown_name_says_did_you_mean_and_lists(argv, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "did you mean 'mptd3-simple'?" in err
    assert "td3-simple" in err and "uavsim models" in err


def test_a_path_keeps_its_own_message(tmp_path, capsys):
    assert main(["evaluate", str(tmp_path / "nope.pt"), "--episodes", "1"]) == 2
    assert "did you mean" not in capsys.readouterr().err


def test_model_path_variable_adds_folders(tmp_path, monkeypatch, capsys):
    mine = tmp_path / "zoo" / "my-agent"
    mine.mkdir(parents=True)
    shutil.copy(models.CHECKOUT_MODELS / "td3-simple" / "actor.pt", mine / "actor.pt")
    monkeypatch.setenv(models.MODEL_PATH_VAR, str(tmp_path / "zoo"))
    assert models.find("my-agent") == mine / "actor.pt"
    assert main(["models"]) == 0
    assert "my-agent: map not stated" in capsys.readouterr().out
