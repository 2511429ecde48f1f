"""Env settings on the command line: ``--env-kwargs KEY=VALUE ...`` for train,
evaluate and record, validated like map files; ``--set`` with "did you mean"; progress bars
by default on a terminal."""
from __future__ import annotations

import json
import re
import sys

import pytest

from uavsim.app.cli import main
from uavsim.app.envs.kwargs import merge, parse

pytest.importorskip("torch")


def test_values_are_json_and_validated_like_map_fields():
    assert parse(["capture_radius=3", "detect_walls=true", "k_T=30.5"]) == {
        "capture_radius": 3, "detect_walls": True, "k_T": 30.5}
    for items, message in ((["capture_radius=-1"], "--env-kwargs capture_radius: must be > 0, got -1"),
                           (["detect_walls=yes"], '--env-kwargs detect_walls: must be true or false, got "yes"'),
                           (["capture_radiu=3"], '--env-kwargs capture_radiu: unknown keyword; did you mean '
                                                 '"capture_radius"?'),
                           (["capture_radius"], "--env-kwargs capture_radius: expected KEY=VALUE"),
                           (["n_rays=4", "n_rays=5"], "--env-kwargs n_rays: given twice")):
        with pytest.raises(ValueError, match=re.escape(message)):
            parse(items)


def test_a_flag_and_env_kwargs_must_agree():
    assert merge({"noise": True}, noise=True, max_steps=None) == {"noise": True}
    with pytest.raises(ValueError, match="--env-kwargs noise=true: --no-noise says otherwise"):
        merge({"noise": True}, noise=False)


@pytest.mark.parametrize("argv", [["evaluate", "mptd3-simple", "--episodes", "1"],
                                  ["record", "--policy", "pursuit", "--out", "x.gif"],
                                  ["train", "--episodes", "1", "--out", "unused"]])
def test_every_command_reports_a_bad_value_with_its_flag(argv, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(argv + ["--env-kwargs", "capture_radius=-1"]) == 2
    assert "--env-kwargs capture_radius: must be > 0, got -1" in capsys.readouterr().err
    assert not (tmp_path / "unused").exists()


def test_train_records_the_settings_in_its_run(tmp_path, capsys):
    run = tmp_path / "run"
    assert main(["train", "--episodes", "1", "--out", str(run), "--no-progress", "--no-tensorboard",
                 "--env-kwargs", "capture_radius=3", "detect_walls=true", "max_steps=20"]) == 0
    record = json.loads((run / "config.json").read_text())
    assert record["env_settings"] == {"capture_radius": 3, "detect_walls": True, "max_steps": 20}
    assert record["scenario_dict"]["episode"]["capture_radius"] == 3
    assert record["scenario_dict"]["lidar"]["detect_walls"] is True
    # resuming keeps the run's own env: a new --env-kwargs is refused
    assert main(["train", "--resume", str(run), "--env-kwargs", "capture_radius=4"]) == 2
    assert "--env-kwargs: cannot change the env when resuming" in capsys.readouterr().err


def test_evaluate_and_record_fly_the_settings(tmp_path, capsys):
    out = tmp_path / "r.json"
    assert main(["evaluate", "mptd3-simple", "--episodes", "2", "--sequential", "--out", str(out),
                 "--env-kwargs", "max_steps=7", "capture_radius=2.5"]) == 0
    data = json.loads(out.read_text())
    assert {"max_steps": 7, "capture_radius": 2.5}.items() <= data["meta"]["env_settings"].items()
    assert 0 < data["mean_steps"] <= 7
    capsys.readouterr()
    assert main(["record", "--policy", "pursuit", "--out", str(tmp_path / "p.gif"), "--size", "120",
                 "--episodes", "2", "--env-kwargs", "max_steps=4"]) == 0
    steps = [int(n) for n in re.findall(r"after (\d+) steps", capsys.readouterr().out)]
    assert steps and max(steps) <= 4


def test_set_says_did_you_mean(tmp_path, capsys):
    assert main(["train", "--episodes", "1", "--out", str(tmp_path / "r"), "--set", "batch_sise=3"]) == 2
    err = capsys.readouterr().err
    assert '--set batch_sise: unknown mptd3 config key; did you mean "batch_size"?' in err


# ---------------------------------------------------------------------------- progress bars
def _tty(monkeypatch, value: bool) -> None:
    monkeypatch.setattr(sys.stderr, "isatty", lambda: value, raising=False)


@pytest.mark.parametrize("tty, flag, shown", [(True, [], True), (False, [], False), (True, ["--no-progress"], False),
                                              (False, ["--progress"], True)])
def test_progress_bar_when_stderr_is_a_terminal(tty, flag, shown, tmp_path, capsys, monkeypatch):
    _tty(monkeypatch, tty)
    assert main(["evaluate", "mptd3-simple", "--episodes", "2", "--sequential", "--out", str(tmp_path / "e.json"),
                 "--env-kwargs", "max_steps=5", *flag]) == 0
    assert ("2/2" in capsys.readouterr().err) == shown
    assert main(["record", "--policy", "pursuit", "--out", str(tmp_path / "p.gif"), "--size", "100",
                 "--env-kwargs", "max_steps=3", *flag]) == 0
    assert ("1/1" in capsys.readouterr().err) == shown
