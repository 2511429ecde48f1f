"""uavsim.app.stats.report: rliable statistics across seeds, checked against values worked out by hand."""
import json

import numpy as np
import pytest

pytest.importorskip("rliable", reason="rliable is not installed (the optional extra: pip install -e .[sweep])")

from agents.metrics import METRICS_HEADER  # noqa: E402
from uavsim.app.stats import intervals  # noqa: E402
from uavsim.app.stats import report as ag  # noqa: E402
from uavsim.app.stats import runs as stats_runs  # noqa: E402

REPS = 300  # enough for the checks here; reports use >= 2000


def test_iqm_and_mean_of_a_known_array():
    # 8 runs: IQM drops the lowest and highest 2 -> mean(1, 1, 1, 1) = 1; mean = 15 / 8
    scores = {"a": np.array([0, 0, 1, 1, 1, 1, 1, 10], dtype=float).reshape(-1, 1)}
    est = intervals.interval_estimates(scores, reps=REPS)["a"]
    assert est["iqm"].point == pytest.approx(1.0)
    assert est["mean"].point == pytest.approx(15 / 8)
    for e in est.values():
        assert e.low <= e.point <= e.high
    # the bootstrap mean can never leave [min, max] of the runs
    assert 0.0 <= est["mean"].low and est["mean"].high <= 10.0


def test_iqm_of_three_runs_is_their_mean_and_constant_runs_have_a_zero_width_interval():
    scores = {"three": np.array([[0.8], [0.9], [1.0]]), "same": np.full((3, 1), 0.97)}
    est = intervals.interval_estimates(scores, reps=REPS)
    assert est["three"]["iqm"].point == pytest.approx(0.9)  # 25 % of 3 runs rounds down to no trimming
    assert est["three"]["mean"].point == pytest.approx(0.9)
    assert (est["same"]["iqm"].low, est["same"]["iqm"].high) == pytest.approx((0.97, 0.97))


def test_intervals_are_reproducible_for_a_seed():
    scores = {"a": np.array([[0.1], [0.5], [0.7], [0.9]])}
    one, two = intervals.interval_estimates(scores, reps=REPS, seed=3), intervals.interval_estimates(scores, reps=REPS, seed=3)
    assert one == two


def test_probability_of_improvement_by_hand():
    separated = {"good": np.array([[0.9], [0.95], [0.99]]), "bad": np.array([[0.1], [0.2], [0.3]])}
    poi = intervals.probability_of_improvement(separated, reps=REPS)
    assert poi[("good", "bad")].point == pytest.approx(1.0)
    assert poi[("good", "bad")].low == pytest.approx(1.0)  # every resample keeps them apart
    assert poi[("bad", "good")].point == pytest.approx(0.0)
    # overlapping: x = (3, 5), y = (1, 4): pairs with x > y are 3>1, 5>1, 5>4 -> 3 of 4
    overlap = {"x": np.array([[3.0], [5.0]]), "y": np.array([[1.0], [4.0]])}
    both = intervals.probability_of_improvement(overlap, reps=REPS)
    assert both[("x", "y")].point == pytest.approx(0.75)
    # ties count half, so the two directions always add up to 1, interval included
    assert both[("y", "x")].point == pytest.approx(0.25)
    assert (both[("y", "x")].low, both[("y", "x")].high) == pytest.approx((1 - both[("x", "y")].high,
                                                                           1 - both[("x", "y")].low))
    ties = intervals.probability_of_improvement({"a": np.array([[1.0], [2.0]]), "b": np.array([[1.0], [3.0]])}, reps=REPS)
    assert ties[("a", "b")].point == pytest.approx(0.25 + 0.125)  # 1>1 half, 2>1: (0.5 + 1 + 0 + 0) / 4


def test_trailing_success_by_hand():
    s = np.array([1, 0, 1, 1, 0], dtype=float)
    assert intervals.trailing_success(s, 2) == pytest.approx([1.0, 0.5, 0.5, 1.0, 0.5])
    assert intervals.trailing_success(s, 100) == pytest.approx([1.0, 0.5, 2 / 3, 0.75, 0.6])


def _write_run(folder, *, algo, seed, success, clip="value", tests=None, sweep_arm=None):
    folder.mkdir(parents=True)
    config = {"algo": algo, "scenario": "simple", "noise": False, "env_id": "uavsim/Pursuit-v0", "seed": seed,
              "episodes": len(success), "checkpoint_every": 50,
              "agent_config": {"batch_size": 256, "grad_clip_mode": clip}}
    if sweep_arm:
        config["sweep"] = {"name": "x", "trial": f"{sweep_arm}-s{seed}", "arm": sweep_arm}
    (folder / "config.json").write_text(json.dumps(config))
    lines = [",".join(METRICS_HEADER)]
    for i, s in enumerate(success, start=1):
        lines.append(f"{i},10,{10 * i},1.0,{'captured' if s else 'timeout'},{s},0.5,,,{i:.3f}")
    (folder / "metrics.csv").write_text("\n".join(lines) + "\n")
    for label, rate in (tests or {}).items():
        (folder / f"eval-{label}.json").write_text(json.dumps({"episodes": 1000, "success_rate": rate}))


def _two_arms(tmp_path):
    rates = {"td3": (0.95, 0.93, 0.97), "mptd3": (0.80, 0.85, 0.90)}
    for algo, per_seed in rates.items():
        for seed, rate in enumerate(per_seed):
            _write_run(tmp_path / "runs" / f"{algo}-s{seed}", algo=algo, seed=seed, success=[0] * 50 + [1] * 150,
                       tests={"simple-s12345": rate, "complex-s12345": rate - 0.1})
    return rates


def test_runs_are_grouped_into_arms_by_config_but_the_seed(tmp_path):
    _two_arms(tmp_path)
    _write_run(tmp_path / "runs" / "mptd3-norm-s0", algo="mptd3", seed=0, clip="norm", success=[1] * 10)
    arms = stats_runs.group_arms(stats_runs.find_run_dirs([tmp_path / "runs"]))
    assert sorted(len(runs) for runs in arms.values()) == [1, 3, 3]
    # labelled by algo, map and what differs between arms of the same algorithm
    assert set(arms) == {"td3 simple", 'mptd3 simple grad_clip_mode="value"', 'mptd3 simple grad_clip_mode="norm"'}
    assert [r.seed for r in arms["td3 simple"]] == [0, 1, 2]
    assert stats_runs.tasks_of(arms) == ["test:complex-s12345", "test:simple-s12345", stats_runs.TRAIN_TASK]


def test_a_sweeps_arm_name_is_the_label(tmp_path):
    for seed in (0, 1):
        _write_run(tmp_path / f"mptd3-value-s{seed}", algo="mptd3", seed=seed, success=[1, 0], sweep_arm="mptd3-value")
        _write_run(tmp_path / f"mptd3-other-s{seed}", algo="mptd3", seed=seed, success=[1, 0], sweep_arm="mptd3-other")
    arms = stats_runs.group_arms(stats_runs.find_run_dirs([tmp_path]))
    assert sorted(arms) == ["mptd3-other", "mptd3-value"] and len(arms["mptd3-value"]) == 2


def test_report_end_to_end(tmp_path):
    rates = _two_arms(tmp_path)
    out = ag.write_report([tmp_path / "runs"], tmp_path / "report", reps=REPS, window=50)
    for name in ("report.md", "stats.json", "intervals.png", "improvement.png", "curves.png"):
        assert (out / name).stat().st_size > 0, name
    stats = json.loads((out / "stats.json").read_text())
    simple = stats["tasks"]["test:simple-s12345"]
    td3 = next(k for k in simple if k.startswith("td3"))
    mptd3 = next(k for k in simple if k.startswith("mptd3"))
    assert simple[td3]["mean"]["point"] == pytest.approx(np.mean(rates["td3"]))
    assert simple[mptd3]["iqm"]["point"] == pytest.approx(np.mean(rates["mptd3"]))
    assert simple[td3]["runs"] == 3
    poi = {(p["x"], p["y"]): p["point"] for p in stats["probability_of_improvement"]["test:simple-s12345"]}
    assert poi[(td3, mptd3)] == pytest.approx(1.0)  # every TD3 seed beats every MPTD3 seed here
    # training success over the last 100 episodes: all 1 in these runs
    assert stats["tasks"][stats_runs.TRAIN_TASK][td3]["iqm"]["point"] == pytest.approx(1.0)
    text = (out / "report.md").read_text()
    assert "95 % CI" in text and "P(" in text


def test_result_files_kept_apart_from_their_runs_are_matched_by_checkpoint(tmp_path):
    for seed, rate in enumerate((0.9, 0.7)):
        run = tmp_path / "runs" / f"td3-s{seed}"
        _write_run(run, algo="td3", seed=seed, success=[1, 1])
        (tmp_path / "results").mkdir(exist_ok=True)
        (tmp_path / "results" / f"eval-td3-s{seed}-complex-s12345.json").write_text(json.dumps(
            {"episodes": 1000, "seed": 12345, "success_rate": rate,
             "meta": {"checkpoint": str(run / "checkpoint.pt"), "scenario": "complex", "noise": False}}))
    (tmp_path / "results" / "eval-other-complex-s12345.json").write_text(json.dumps(
        {"episodes": 10, "seed": 12345, "success_rate": 0.0, "meta": {"checkpoint": "/elsewhere/checkpoint.pt",
                                                                      "scenario": "complex", "noise": False}}))
    result = ag.aggregate([tmp_path / "runs", tmp_path / "results"], reps=REPS)
    (arm,) = result["arms"]
    assert [r.tests for r in result["arms"][arm]] == [{"test:complex-s12345": 0.9}, {"test:complex-s12345": 0.7}]
    assert result["stats"]["test:complex-s12345"][arm]["mean"].point == pytest.approx(0.8)


def test_learning_curves_of_known_runs(tmp_path):
    for seed in range(3):
        _write_run(tmp_path / f"a-s{seed}", algo="td3", seed=seed, success=[1] * 40)
    arms = stats_runs.group_arms(stats_runs.find_run_dirs([tmp_path]))
    (curve,) = intervals.learning_curves(arms, window=10, points=5, reps=REPS).values()
    assert curve.episodes.tolist() == [10, 18, 25, 32, 40]
    assert curve.iqm == pytest.approx(1.0) and curve.low == pytest.approx(1.0) and curve.high == pytest.approx(1.0)
    assert curve.runs == 3


def test_no_runs_is_a_clear_error(tmp_path):
    with pytest.raises(stats_runs.AggregateError, match="no training run folders"):
        stats_runs.find_run_dirs([tmp_path])
    with pytest.raises(stats_runs.AggregateError, match="no such file or folder"):
        stats_runs.find_run_dirs([tmp_path / "missing"])


def test_tracking_rate_is_a_task_of_its_own_from_each_files_outcome_counts(tmp_path):
    """Three seeds per arm, eval files as older code wrote them (outcome counts, no tracking_rate):
    the tracking task's IQM is the mean over the seeds' 1 - (collision + out of bounds) / 1000, and
    P(X > Y) is rliable's on the same scores, checked by hand (Mann-Whitney, ties counted half)."""
    from rliable import metrics

    counts = {  # per seed: (captured, collision, out_of_bounds, timeout) out of 1000
        "a": [(939, 0, 7, 54), (988, 0, 6, 6), (978, 0, 8, 14)],   # tracking 0.993, 0.994, 0.992
        "b": [(892, 0, 16, 92), (863, 0, 17, 120), (907, 0, 8, 85)]}  # tracking 0.984, 0.983, 0.992
    for arm, seeds in counts.items():
        for seed, (c, x, o, t) in enumerate(seeds):
            run = tmp_path / f"{arm}-s{seed}"
            _write_run(run, algo="mptd3", seed=seed, success=[1, 0], sweep_arm=arm)
            (run / "eval-simple-s12345.json").write_text(json.dumps({
                "episodes": 1000, "seed": 12345, "success_rate": c / 1000, "collision_rate": x / 1000,
                "out_of_bounds_rate": o / 1000, "timeout_rate": t / 1000,
                "outcomes": {"captured": c, "collision": x, "out_of_bounds": o, "timeout": t},
                "meta": {"scenario": "simple", "noise": False}}))
    result = ag.aggregate([tmp_path], reps=REPS, tasks=["test:simple-s12345", "tracking:simple-s12345"])
    assert stats_runs.tracking_task("test:simple-s12345") == "tracking:simple-s12345"
    track = result["stats"]["tracking:simple-s12345"]
    assert track["a"]["iqm"].point == pytest.approx((0.993 + 0.994 + 0.992) / 3)
    assert track["b"]["iqm"].point == pytest.approx((0.984 + 0.983 + 0.992) / 3)
    assert result["stats"]["test:simple-s12345"]["a"]["iqm"].point == pytest.approx((0.939 + 0.988 + 0.978) / 3)
    # P(a > b) by hand: a's 0.993, 0.994 beat all three of b's; 0.992 beats 0.984, 0.983, ties 0.992
    p = result["poi"]["tracking:simple-s12345"][("a", "b")].point
    assert p == pytest.approx((3 + 3 + 2.5) / 9)
    a = np.array([[0.993], [0.994], [0.992]])
    b = np.array([[0.984], [0.983], [0.992]])
    assert p == pytest.approx(float(metrics.probability_of_improvement(a, b)))
    assert result["poi"]["test:simple-s12345"][("a", "b")].point == pytest.approx(1.0)
