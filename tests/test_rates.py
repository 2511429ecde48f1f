"""The capture rate and the tracking rate of an evaluation, and result files that never replace one
of other settings without a word."""
from __future__ import annotations

import json
import re

import pytest

from uavsim.app.evaluation.batched import EpisodeRecord, summarize
from uavsim.app.evaluation.results import (check_overwrite, format_rates, format_table, rates_of, result_settings,
                                   settings_digest, settings_name, tracking_rate)

COUNTS = {"captured": 968, "collision": 3, "out_of_bounds": 7, "timeout": 22}
"""1000 episodes by hand: capture 968 / 1000 = 0.968; tracking 1 - (3 + 7) / 1000 = 0.990."""


def _records(counts):
    out, i = [], 0
    for outcome, n in counts.items():
        for _ in range(n):
            out.append(EpisodeRecord(i, 100 + i, outcome, outcome == "captured", 500 if outcome == "timeout" else 100,
                                     1.0, None))
            i += 1
    return out


def test_summarize_gives_both_rates_from_the_outcome_counts():
    r = summarize(_records(COUNTS), seed=100)
    assert r.episodes == 1000
    assert r.capture_rate == r.success_rate == pytest.approx(0.968)
    assert r.tracking_rate == pytest.approx(0.990)
    assert r.timeout_rate == pytest.approx(0.022)  # a timeout counts as tracked, not as captured
    d = r.to_dict()
    assert d["capture_rate"] == d["success_rate"] and d["tracking_rate"] == pytest.approx(0.99)


def test_tracking_rate_counts_only_collisions_and_exits_as_failures():
    assert tracking_rate({"captured": 1, "timeout": 3}, 4) == 1.0
    assert tracking_rate({"collision": 1, "out_of_bounds": 1, "timeout": 2}, 4) == 0.5
    with pytest.raises(ValueError, match="episodes"):
        tracking_rate({}, 0)


def test_rates_of_an_old_file_without_tracking_rate():
    old = {"episodes": 1000, "success_rate": 0.939, "collision_rate": 0.0, "out_of_bounds_rate": 0.007,
           "timeout_rate": 0.054, "outcomes": {"captured": 939, "collision": 0, "out_of_bounds": 7, "timeout": 54}}
    capture, tracking = rates_of(old)
    assert capture == 0.939 and tracking == pytest.approx(0.993)
    no_counts = {k: v for k, v in old.items() if k != "outcomes"}
    assert rates_of(no_counts)[1] == pytest.approx(0.993)  # from the two failure rates
    with pytest.raises(KeyError):
        rates_of({"episodes": 3})


def test_table_and_line_show_both_rates():
    table = format_table(summarize(_records(COUNTS), seed=0))
    lines = dict(line.split("  ", 1) for line in table.splitlines())
    assert lines["capture rate"].strip() == "96.8 %"
    assert lines["tracking rate"].strip().startswith("99.0 %")
    assert "success rate" not in table
    assert format_rates(0.968, 0.993) == "capture rate 96.8 %  tracking rate 99.3 %"


def _result(**meta):
    base = {"env_id": "uavsim/Pursuit-v0", "scenario_hash": "aa", "noise": False, "env_settings": {},
            "checkpoint": "runs/x/checkpoint.pt"}
    return {"episodes": 1000, "seed": 12345, "meta": {**base, **meta}}


def test_default_names_differ_when_the_settings_differ(tmp_path):
    path = tmp_path / "eval-x-simple-s12345.json"
    base = result_settings(_result())
    others = [result_settings(_result(scenario_hash="bb")), result_settings(_result(noise=True)),
              result_settings(_result(env_settings={"capture_radius": 3})),
              result_settings({**_result(), "episodes": 100}), result_settings({**_result(), "seed": 1})]
    names = {settings_name(path, s).name for s in [base, *others]}
    assert len(names) == 1 + len(others)
    assert settings_name(path, base) == settings_name(path, result_settings(_result()))  # same settings, same name
    assert settings_name(path, base).name == f"eval-x-simple-s12345-n1000-{settings_digest(base)}.json"
    assert len(settings_digest(base)) == 8


def test_check_overwrite_refuses_other_settings_and_allows_the_same(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    path = tmp_path / "r.json"
    check_overwrite(path, result_settings(_result()))  # nothing there yet
    path.write_text(json.dumps(_result()))
    check_overwrite(path, result_settings(_result()), "runs/x/checkpoint.pt")  # the same run again
    with pytest.raises(ValueError, match=r"r\.json: holds a result of other settings \(noise False there, True now"):
        check_overwrite(path, result_settings(_result(noise=True)))
    with pytest.raises(ValueError, match="checkpoint 'runs/x/checkpoint.pt' there, 'runs/y/checkpoint.pt' now"):
        check_overwrite(path, result_settings(_result()), "runs/y/checkpoint.pt")
    path.write_text("[1, 2]")
    with pytest.raises(ValueError, match="not a result file"):
        check_overwrite(path, result_settings(_result()))


def test_evaluate_command_names_results_by_their_settings(tmp_path, monkeypatch, capsys):
    pytest.importorskip("torch")
    from uavsim.app.cli import main

    monkeypatch.chdir(tmp_path)
    my_map = tmp_path / "my-map.json"
    my_map.write_text(json.dumps({"name": "my-map", "obstacles": [{"x": 150, "y": 150, "radius": 20}]}))
    common = ["evaluate", "mptd3-simple", "--episodes", "2", "--workers", "1", "--threads", "1"]
    assert main([*common, "--scenario", str(my_map)]) == 0
    assert main([*common, "--scenario", str(my_map), "--env-kwargs", "capture_radius=3"]) == 0
    assert main([*common, "--scenario", str(my_map), "--noise"]) == 0
    out = capsys.readouterr().out
    assert len(re.findall(r"deterministic policy: capture rate \d+\.\d %  tracking rate \d+\.\d %\n", out)) == 3
    files = sorted((tmp_path / "results").glob("eval-*.json"))
    assert len(files) == 3 and all(f.name.startswith("eval-mptd3-simple-my-map") for f in files)
    settings = [json.loads(f.read_text())["meta"]["env_settings"] for f in files]
    assert len({json.dumps(s, sort_keys=True) for s in settings}) == 3  # {}, capture_radius, noise
    # an explicit --out holding another setting's result is refused, and replaced with --overwrite
    first = next(f for f in files if json.loads(f.read_text())["meta"]["env_settings"] == {})
    assert main([*common, "--scenario", str(my_map), "--noise", "--out", str(first)]) == 2
    assert "holds a result of other settings" in capsys.readouterr().err
    assert json.loads(first.read_text())["meta"]["noise"] is False
    assert main([*common, "--scenario", str(my_map), "--noise", "--out", str(first), "--overwrite"]) == 0
    assert json.loads(first.read_text())["meta"]["noise"] is True


def test_sweep_summary_gives_both_rates_of_the_committed_study_files():
    """The committed eval files predate tracking_rate: the summary derives it from their counts
    (td3-s0 on simple: 892 captured, 0 collisions, 16 out of bounds, 92 timeouts of 1000)."""
    from pathlib import Path

    from uavsim.app.sweep.summary import summary_rows

    study = Path(__file__).resolve().parents[1] / "runs" / "sweeps" / "study"
    row = next(r for r in summary_rows(study) if r["trial"] == "td3-s0")
    assert row["test_simple-s12345"] == pytest.approx(0.892)
    assert row["tracking_simple-s12345"] == pytest.approx(1 - 16 / 1000)
