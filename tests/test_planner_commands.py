"""``--policy planner`` in ``uavsim evaluate`` and ``uavsim record``, and ``planner`` as a MODEL of
``uavsim maps benchmark``: each flight against ``uavsim.planner.fly_episode`` with the same seeds,
the either/or errors, and the planner's line and shortfall table in the benchmark's plot and tables."""
from __future__ import annotations

import json

import gymnasium as gym
import pytest

import uavsim  # noqa: F401  (registers the env)
from uavsim.app.plots import density as density_plot
from uavsim.app.cli import main
from uavsim.planner import PlannerPolicy, fly_episode

TINY_MAP = {"name": "tiny-wall", "arena": {"width": 80, "height": 80},
            "obstacles": [{"x": 40.0, "y": 20.0, "radius": 12.0}, {"x": 40.0, "y": 60.0, "radius": 12.0}],
            "episode": {"max_steps": 300}}
"""Two circles across the middle of a small arena, a gap between them: quick episodes with a way to plan."""


@pytest.fixture
def tiny_map(tmp_path):
    path = tmp_path / "tiny-wall.json"
    path.write_text(json.dumps(TINY_MAP))
    return path


def _expected(seeds):
    """The planner's own flights of ``seeds`` on the tiny map (the independent reference)."""
    env = gym.make("uavsim/Pursuit-v0", scenario=TINY_MAP)
    planner = PlannerPolicy(env.unwrapped.scenario)
    try:
        return [fly_episode(env, planner, seed=s) for s in seeds]
    finally:
        env.close()


def test_evaluate_policy_planner_writes_the_episodes_fly_episode_flies(tiny_map, tmp_path, capsys):
    out = tmp_path / "eval.json"
    rc = main(["evaluate", "--policy", "planner", "--scenario", str(tiny_map), "--episodes", "3", "--seed", "7",
               "--out", str(out), "--no-progress"])
    assert rc == 0
    data = json.loads(out.read_text())
    expected = _expected([7, 8, 9])
    letters = {"captured": "c", "collision": "x", "out_of_bounds": "o", "timeout": "t"}
    assert data["per_episode"] == {"outcomes": "".join(letters[e["outcome"]] for e in expected),
                                   "steps": [e["steps"] for e in expected]}
    captured = sum(e["outcome"] == "captured" for e in expected) / 3
    failed = sum(e["outcome"] in ("collision", "out_of_bounds") for e in expected) / 3
    assert data["capture_rate"] == data["success_rate"] == pytest.approx(captured)
    assert data["tracking_rate"] == pytest.approx(1 - failed)
    assert data["mean_return"] == pytest.approx(sum(e["return"] for e in expected) / 3)
    assert data["meta"]["policy"] == "planner" and data["meta"]["checkpoint"] is None
    assert data["meta"]["scenario_name"] == "tiny-wall" and data["seed"] == 7
    assert "capture rate" in capsys.readouterr().out


def test_evaluate_policy_pursuit_batched_equals_sequential(tiny_map, tmp_path):
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    common = ["evaluate", "--policy", "pursuit", "--scenario", str(tiny_map), "--episodes", "3", "--no-progress"]
    assert main([*common, "--out", str(a), "--workers", "1"]) == 0
    assert main([*common, "--out", str(b), "--sequential"]) == 0
    da, db = json.loads(a.read_text()), json.loads(b.read_text())
    assert da["per_episode"] == db["per_episode"] and da["meta"]["policy"] == "pursuit"


@pytest.mark.parametrize("argv, message", [
    (["evaluate", "mptd3-simple", "--policy", "planner"], "not both"),
    (["evaluate"], "give a CHECKPOINT"),
])
def test_evaluate_wants_a_checkpoint_or_a_policy(argv, message, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and "--policy" in err


def test_evaluate_policy_refuses_another_policys_result_file(tiny_map, tmp_path, capsys):
    out = tmp_path / "eval.json"
    base = ["evaluate", "--scenario", str(tiny_map), "--episodes", "1", "--out", str(out), "--no-progress"]
    assert main([*base, "--policy", "pursuit", "--sequential"]) == 0
    capsys.readouterr()
    assert main([*base, "--policy", "planner"]) == 2
    assert "'pursuit', not --policy planner" in capsys.readouterr().err
    assert main([*base, "--policy", "planner", "--overwrite"]) == 0


def test_record_policy_planner_records_the_planners_flight(tiny_map, tmp_path):
    from uavsim.app.recording.video import record

    rec = record("planner", scenario=str(tiny_map), out=tmp_path / "flight.gif", episodes=2, seed=3, size=120,
                 fps=10, hold=0)
    assert rec.name.startswith("planning pursuer")
    # episode 2 continues the env's RNG after episode 1 (record's seeding): fly the same way
    env = gym.make("uavsim/Pursuit-v0", scenario=TINY_MAP)
    planner = PlannerPolicy(env.unwrapped.scenario)
    expected = [fly_episode(env, planner, seed=3), fly_episode(env, planner, seed=None)]
    env.close()
    assert [(o, s) for _, o, s, _ in rec.episodes] == [(e["outcome"], e["steps"]) for e in expected]
    assert (tmp_path / "flight.gif").stat().st_size > 0 and len(rec.pngs) == 2


def test_record_and_watch_offer_the_planner(capsys):
    assert main(["record", "mptd3-simple", "--policy", "planner", "--out", "x.gif"]) == 2
    assert "random|pursuit|planner" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["watch", "--policy", "nonsense"])
    assert "planner" in capsys.readouterr().err


def test_benchmark_flies_the_planner_with_the_suites_episode_seeds(tmp_path):
    from uavsim.app.density.suite import SuiteSpec, layout_doc

    out = tmp_path / "bench"
    rc = main(["maps", "benchmark", "planner", "--levels", "2", "--layouts", "2", "--episodes", "2",
               "--max-count", "4", "--out", str(out), "--no-progress"])
    assert rc == 0
    data = json.loads((out / "benchmark.json").read_text())
    assert data["models"][0]["label"] == "planner" and data["models"][0]["source"] == "planner"
    spec = SuiteSpec(**data["suite"]["spec"])
    level = data["suite"]["levels"][1]
    for lay in level["layouts"]:
        result = next(r for r in data["results"] if r["level"] == 1 and r["slot"] == lay["slot"])
        env = gym.make("uavsim/Pursuit-v0", scenario=layout_doc(lay["obstacles"], spec, level["count"], lay["seed"]))
        planner = PlannerPolicy(env.unwrapped.scenario)
        seeds = [12345 + lay["slot"] * 100_000 + i for i in range(2)]
        flown = [fly_episode(env, planner, seed=s) for s in seeds]
        env.close()
        assert result["first_episode_seed"] == seeds[0]
        assert result["outcomes"]["captured"] == sum(f["outcome"] == "captured" for f in flown)
        assert result["mean_steps"] == pytest.approx(sum(f["steps"] for f in flown) / 2)
    assert "planner" in (out / "benchmark.md").read_text()


def _rows(model, captures):
    """Aggregated rows of one model: level k at density k / 10 with capture rate captures[k]."""
    def rate(v):
        return {"mean": v, "lo": v, "hi": v}
    return [{"model": model, "level": k, "count": 10 * k, "layouts": 1, "episodes": 10, "density": k / 10,
             "success": rate(c), "tracking": rate(1.0), "collision": rate(0.0), "out_of_bounds": rate(0.0),
             "timeout": rate(1 - c)} for k, c in enumerate(captures)]


def test_the_plot_draws_the_planner_black_and_dashed_and_lists_it_first():
    rows = _rows("agent", [0.9, 0.5]) + _rows("planner", [1.0, 0.8])
    fig = density_plot.density_figure(rows)
    capture = fig.axes[0]
    lines = {line.get_label(): line for line in capture.get_lines() if not line.get_label().startswith("_")}
    bound = lines[density_plot.PLANNER_LEGEND]
    assert bound.get_linestyle() == "--" and bound.get_color() == "k"
    assert list(bound.get_ydata()) == [100.0, 80.0]
    assert lines["agent"].get_linestyle() == "-"
    legend = fig.axes[-1].get_legend()
    assert [t.get_text() for t in legend.get_texts()] == [density_plot.PLANNER_LEGEND, "agent"]
    assert density_plot.PLANNER_LEGEND not in [ln.get_label() for ln in density_plot.density_figure(
        _rows("agent", [0.9, 0.5])).axes[0].get_lines()]


def test_the_tables_split_each_shortfall_into_map_and_agent():
    rows = _rows("agent", [0.9, 0.5]) + _rows("planner", [1.0, 0.8])
    flyers = [{"label": m, "flown_with": {}, "notes": []} for m in ("agent", "planner")]
    table = density_plot.markdown_tables(rows, flyers, {"layouts": 1, "episodes": 10})
    assert "| density | circles | median gap | map | agent |" in table
    assert "| 0.0 % | 0 | - | 0 | +10 |" in table  # the map loses nothing, the agent 10 points
    assert "| 10.0 % | 10 | - | 20 | +30 |" in table  # 50 lost: 20 by the map, 30 by the agent
    without = density_plot.markdown_tables(_rows("agent", [0.9, 0.5]), flyers[:1], {"layouts": 1, "episodes": 10})
    assert "| map |" not in without
