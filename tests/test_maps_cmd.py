"""``uavsim maps benchmark``: the command end to end on tiny suites."""
import functools
import json
import stat

import numpy as np
import pytest

from uavsim.app import envs
from uavsim.app.evaluation.batched import episode_records
from uavsim.app.cli import main
from uavsim.app.density.suite import SuiteSpec, build_suite, layout_doc
from uavsim.app.density.flying import episode_seeds, resolve_flyer
from uavsim.policies import pursuit_policy

TINY = ["--levels", "2", "--layouts", "2", "--episodes", "2", "--max-count", "6"]


def _fly_sequential(doc, settings, policy_for, seeds):
    env = envs.make_env(envs.EnvChoice(envs.DEFAULT_ENV, doc, doc["name"], settings))
    try:
        policy = policy_for(env.unwrapped.scenario)
        return episode_records(policy, [env], seeds)
    finally:
        env.close()


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("bench")
    rc = main(["maps", "benchmark", "pursuit", *TINY, "--out", str(out), "--save-maps", str(out / "maps"),
               "--no-progress"])
    assert rc == 0
    return out


def test_writes_json_png_and_table(tiny_run, capsys):
    for name in ("benchmark.json", "benchmark.png", "benchmark.md"):
        path = tiny_run / name
        assert path.is_file() and stat.S_IMODE(path.stat().st_mode) == 0o644
    data = json.loads((tiny_run / "benchmark.json").read_text())
    assert [lv["count"] for lv in data["suite"]["levels"]] == [0, 6]
    assert len(data["results"]) == 4 and len(data["summary"]) == 2
    for r in data["results"]:
        assert r["episodes"] == 2 and sum(r["outcomes"].values()) == 2
        assert r["success"] == r["outcomes"]["captured"] / 2
        assert r["tracking"] == 1 - (r["outcomes"]["collision"] + r["outcomes"]["out_of_bounds"]) / 2
        assert r["first_episode_seed"] == 12345 + 100_000 * r["slot"]
        assert len(r["failures"]) == 2 - r["outcomes"]["captured"]
    assert data["models"] == [{"label": "pursuit", "source": "scripted", "trained_on": "(scripted, no training)",
                               "flown_with": {}, "notes": []}]
    from PIL import Image

    with Image.open(tiny_run / "benchmark.png") as im:
        assert im.format == "PNG" and im.size[0] > 800 and im.size[1] > 600
    table = (tiny_run / "benchmark.md").read_text()
    assert "| density | circles | median gap | pursuit |" in table and table.count("| 6 |") == 3  # capture, tracking, failures
    assert table.startswith("Capture rate (%") and "\nTracking rate (%, 1 - collision - out of bounds" in table
    for row in data["summary"]:  # the mean over the level's two layouts of each rate
        layouts = [r for r in data["results"] if r["level"] == row["level"]]
        for rate in ("success", "tracking"):
            assert row[rate]["mean"] == pytest.approx(sum(r[rate] for r in layouts) / 2)
    gap = data["suite"]["levels"][1]["median_gap"]
    assert gap > 0 and f"| 6 | {gap:.1f} |" in table and "| 0 | - |" in table
    assert len(list((tiny_run / "maps").glob("density-n*.json"))) == 4


def test_results_are_the_episodes_flown_one_by_one(tiny_run):
    """The batched benchmark's outcomes on a map equal a sequential flight of the same seeds."""
    data = json.loads((tiny_run / "benchmark.json").read_text())
    spec = SuiteSpec(**data["suite"]["spec"])
    level = data["suite"]["levels"][1]
    for lay, result in zip(level["layouts"], data["results"][2:]):
        doc = layout_doc(lay["obstacles"], spec, level["count"], lay["seed"])
        records = _fly_sequential(doc, {}, lambda sc: (lambda obs: pursuit_policy(sc)(obs[0])[None]),
                                  episode_seeds(lay["slot"], 2))
        counts = {o: sum(r.outcome == o for r in records) for o in result["outcomes"]}
        assert counts == result["outcomes"]
        assert result["mean_steps"] == pytest.approx(np.mean([r.steps for r in records]))
    saved = json.loads((tiny_run / "maps" / f"{level['layouts'][0]['name']}.json").read_text())
    assert saved == layout_doc(level["layouts"][0]["obstacles"], spec, level["count"], level["layouts"][0]["seed"])


def test_list_prints_the_suite_and_flies_nothing(tmp_path, capsys):
    rc = main(["maps", "benchmark", "--list", *TINY, "--out", str(tmp_path)])
    assert rc == 0
    out = capsys.readouterr().out
    suite = build_suite(SuiteSpec(levels=2, layouts=2, max_count=6))
    assert "level 0:   0 circles" in out and "level 1:   6 circles" in out
    assert " ".join(str(x.seed) for x in suite.levels[1]) in out
    assert "layout seeds 10000-10019" in out
    assert not any(tmp_path.iterdir())


def test_errors_name_the_problem(capsys):
    assert main(["maps", "benchmark"]) == 2
    assert "name at least one MODEL" in capsys.readouterr().err
    assert main(["maps", "benchmark", "mptd3-simpel", "--list"]) == 2
    assert "did you mean 'mptd3-simple'" in capsys.readouterr().err


def test_each_model_flies_with_its_training_lidar():
    walls = resolve_flyer("mptd3-kT30-walls-simple")
    assert walls.settings == {"detect_walls": True, "k_T": 30.0} and walls.notes == []
    assert resolve_flyer("mptd3-noise-simple").settings == {"noise": True}
    assert resolve_flyer("mptd3-simple").settings == {}
    from uavsim.app.zoo.catalog import find

    by_path = resolve_flyer(str(find("mptd3-kT30-walls-simple")))
    assert by_path.label == "mptd3-kT30-walls-simple" and by_path.settings == walls.settings


def test_results_record_policy_files_without_this_machines_paths(tmp_path, monkeypatch):
    # the shipped models lie in the checkout: recorded relative to it, from any working directory
    monkeypatch.chdir(tmp_path)
    assert resolve_flyer("mptd3-simple").source == "models/mptd3-simple/actor.pt"
    from uavsim.app.density.flying import _portable

    (tmp_path / "runs" / "a").mkdir(parents=True)
    assert _portable(tmp_path / "runs" / "a" / "checkpoint.pt") == "runs/a/checkpoint.pt"
    assert _portable("/elsewhere/x.pt") == "/elsewhere/x.pt"


def test_a_walls_agent_is_flown_with_walls_visible(tmp_path):
    out = tmp_path / "b"
    assert main(["maps", "benchmark", "mptd3-kT30-walls-simple", "--levels", "2", "--layouts", "1",
                 "--episodes", "3", "--max-count", "8", "--out", str(out), "--no-progress"]) == 0
    data = json.loads((out / "benchmark.json").read_text())
    assert data["models"][0]["flown_with"] == {"detect_walls": True, "k_T": 30.0}
    level = data["suite"]["levels"][1]
    lay = level["layouts"][0]
    doc = layout_doc(lay["obstacles"], SuiteSpec(**data["suite"]["spec"]), level["count"], lay["seed"])
    flyer = resolve_flyer("mptd3-kT30-walls-simple")
    seeds = episode_seeds(0, 3)
    steps = {walls: [r.steps for r in _fly_sequential(doc, {"detect_walls": walls, "k_T": 30.0},
                                                       functools.partial(flyer.make_policy), seeds)]
             for walls in (True, False)}
    assert steps[True] != steps[False]  # the lidar setting matters on this map
    result = data["results"][-1]
    assert result["mean_steps"] == pytest.approx(np.mean(steps[True]))


def test_merge_keeps_an_earlier_runs_models(tiny_run, tmp_path, capsys):
    earlier = json.loads((tiny_run / "benchmark.json").read_text())
    out = tmp_path / "merged"
    assert main(["maps", "benchmark", "mptd3-kT30-walls-simple", *TINY, "--merge", str(tiny_run / "benchmark.json"),
                 "--out", str(out), "--no-progress"]) == 0
    data = json.loads((out / "benchmark.json").read_text())
    assert [m["label"] for m in data["models"]] == ["pursuit", "mptd3-kT30-walls-simple"]
    assert [r for r in data["results"] if r["model"] == "pursuit"] == earlier["results"]
    assert sum(r["model"] == "mptd3-kT30-walls-simple" for r in data["results"]) == 4
    assert "| density | circles | median gap | pursuit | mptd3-kT30-walls-simple |" in capsys.readouterr().out
    # another protocol cannot be merged
    assert main(["maps", "benchmark", "pursuit", *TINY, "--episodes", "3", "--merge", str(out / "benchmark.json"),
                 "--out", str(tmp_path / "x")]) == 2
    assert "--merge" in (err := capsys.readouterr().err) and "its episodes is not this run's (2 there)" in err


def test_paired_comparison_by_hand():
    from uavsim.app.plots.density import paired_comparison

    # two models on 3 layouts (two sparse, one dense): a - b = +0.2, +0.4, -0.3
    rows = [{"model": m, "level": lv, "slot": 0, "density": d, "success": s}
            for m, vals in (("a", (0.9, 0.8, 0.3)), ("b", (0.7, 0.4, 0.6)))
            for lv, (d, s) in enumerate(zip((0.0, 0.1, 0.4), vals))]
    out = {r["part"]: r for r in paired_comparison(rows, "a")}
    assert set(out) == {"all", "<= 30 %", "> 30 %"}
    everything = out["all"]
    assert everything["diff"] == pytest.approx((0.2 + 0.4 - 0.3) / 3) and everything["layouts"] == 3
    assert (everything["better"], everything["worse"]) == (2, 1)
    assert everything["reference_mean"] == pytest.approx(2.0 / 3) and everything["model_mean"] == pytest.approx(1.7 / 3)
    # the bootstrap means of resampled differences lie between the smallest and the largest difference
    assert -0.3 - 1e-12 <= everything["lo"] <= everything["diff"] <= everything["hi"] <= 0.4 + 1e-12
    assert out["<= 30 %"]["diff"] == pytest.approx(0.3) and out["> 30 %"]["lo"] == out["> 30 %"]["hi"] == pytest.approx(-0.3)
    with pytest.raises(ValueError, match="--reference c: not among"):
        paired_comparison(rows, "c")


def test_reference_names_the_paired_tables_model(tiny_run, tmp_path, capsys):
    out = tmp_path / "ref"
    assert main(["maps", "benchmark", "mptd3-kT30-walls-simple", *TINY, "--merge", str(tiny_run / "benchmark.json"),
                 "--reference", "mptd3-kT30-walls-simple", "--out", str(out), "--no-progress"]) == 0
    table = (out / "benchmark.md").read_text()
    assert "Paired over the same layouts: mptd3-kT30-walls-simple minus each model" in table
    assert "| all (4) | pursuit |" in table
    capsys.readouterr()
    assert main(["maps", "benchmark", "pursuit", *TINY, "--reference", "nobody", "--out", str(tmp_path / "x"),
                 "--no-progress"]) == 2
    assert "--reference nobody: not among the models of this benchmark (pursuit)" in capsys.readouterr().err


def test_merge_alone_rerenders_an_older_benchmark_with_its_tracking_rate(tiny_run, tmp_path, capsys):
    """A benchmark written before the tracking rate was recorded: re-rendered (no MODEL, no flying),
    each layout's tracking rate comes from its outcome counts."""
    old = json.loads((tiny_run / "benchmark.json").read_text())
    for r in old["results"]:
        r.pop("tracking")
        r["outcomes"] = {"captured": 0, "collision": 1, "out_of_bounds": 0, "timeout": 1}  # counts set by hand
    for row in old["summary"]:
        row.pop("tracking")
    (tmp_path / "old").mkdir()
    (tmp_path / "old" / "benchmark.json").write_text(json.dumps(old))
    out = tmp_path / "again"
    assert main(["maps", "benchmark", *TINY, "--merge", str(tmp_path / "old" / "benchmark.json"), "--out", str(out),
                 "--no-progress"]) == 0
    data = json.loads((out / "benchmark.json").read_text())
    assert [r["tracking"] for r in data["results"]] == [0.5] * 4  # 1 - (1 + 0) / 2
    assert all(row["tracking"] == {"mean": 0.5, "lo": 0.5, "hi": 0.5} for row in data["summary"])
    assert [m["label"] for m in data["models"]] == ["pursuit"]
    assert "Tracking rate (%" in capsys.readouterr().out


def test_default_folders_differ_by_settings_and_a_foreign_out_is_refused(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["maps", "benchmark", "pursuit", *TINY, "--no-progress"]) == 0
    assert main(["maps", "benchmark", "pursuit", *TINY, "--episodes", "3", "--no-progress"]) == 0
    folders = sorted((tmp_path / "results").glob("maps-benchmark-*"))
    assert len(folders) == 2 and all(len(f.name) == len("maps-benchmark-") + 8 for f in folders)
    episodes = {json.loads((f / "benchmark.json").read_text())["episodes"] for f in folders}
    assert episodes == {2, 3}
    two = next(f for f in folders if json.loads((f / "benchmark.json").read_text())["episodes"] == 2)
    capsys.readouterr()
    # other settings into a folder that holds a benchmark: refused before anything flies
    assert main(["maps", "benchmark", "pursuit", *TINY, "--episodes", "3", "--out", str(two)]) == 2
    assert "holds a benchmark of other settings (its episodes is not this run's)" in capsys.readouterr().err
    # another model alone would drop pursuit's results: refused; merged, it keeps them
    assert main(["maps", "benchmark", "mptd3-kT30-walls-simple", *TINY, "--out", str(two)]) == 2
    assert "it holds pursuit, which this run would drop" in capsys.readouterr().err
    assert json.loads((two / "benchmark.json").read_text())["episodes"] == 2
    assert main(["maps", "benchmark", "pursuit", *TINY, "--episodes", "3", "--out", str(two), "--overwrite",
                 "--no-progress"]) == 0
    assert json.loads((two / "benchmark.json").read_text())["episodes"] == 3
