"""The study's section of RESULTS.md (research.study_report) on a tiny two-arm sweep whose test
results are set by hand: the IQM of the capture and the tracking rate, its interval and the
probability of improvement against figures worked out independently."""
import json
from pathlib import Path

import pytest

from uavsim.app.sweep.spec import load_sweep
from uavsim.app.sweep.trials import run_trial
from research.study_report import study_md
from uavsim.app.sweep.arms import TASKS, TRACKING_TASKS

SPEC = {"name": "study", "episodes": 2, "checkpoint_every": 1, "tensorboard": False,
        "base": {"scenario": "simple", "env": {"max_steps": 30},
                 "agent": {"learning_starts": 20, "batch_size": 8, "hidden_sizes": [16, 16]}},
        "arms": [{"name": "td3", "algo": "td3"},
                 {"name": "mptd3-value", "algo": "mptd3", "agent": {"grad_clip_mode": "value"}}],
        "grid": {"seed": [0, 1, 2]},
        "evaluate": {"scenarios": ["simple", "complex"], "episodes": 2}}
# test capture rates set by hand: (trial -> (simple, complex)); seed 2 of both arms is not run
RATES = {"td3-s0": (0.50, 0.90), "td3-s1": (0.70, 0.94),
         "mptd3-value-s0": (0.90, 0.96), "mptd3-value-s1": (0.80, 0.98)}
# out-of-bounds shares on simple (none on complex, no collisions); the rest of each test times out.
# Tracking on simple: td3 0.90, 1.00 (mean 0.95); mptd3-value 1.00, 0.95 (mean 0.975); on complex 1.0
OOB = {"td3-s0": 0.10, "mptd3-value-s1": 0.05}
EPISODES = 100


def _sweep(folder: Path, spec: dict, rates: dict) -> Path:
    """A sweep folder whose trials named in ``rates`` are run (2 episodes) and given those test rates."""
    import torch

    torch.set_num_threads(1)
    folder.mkdir()
    (folder / "sweep.json").write_text(json.dumps(spec))
    s = load_sweep(folder / "sweep.json")
    for t in s.trials:
        if t.name in rates:
            run_trial(t, folder / t.name, episodes=2, checkpoint_every=1, evaluate=s.evaluate,
                      tensorboard=False, threads=None)
            for scenario, rate in zip(("simple", "complex"), rates[t.name]):
                path = folder / t.name / f"eval-{scenario}-s12345.json"
                data = json.loads(path.read_text())
                oob = OOB.get(t.name, 0.0) if scenario == "simple" else 0.0
                captured, out = round(rate * EPISODES), round(oob * EPISODES)
                # as older code wrote them: outcome counts, no tracking_rate (the report derives it)
                data.update(episodes=EPISODES, success_rate=rate, timeout_rate=round(1 - rate - oob, 3),
                            out_of_bounds_rate=oob, collision_rate=0.0,
                            outcomes={"captured": captured, "collision": 0, "out_of_bounds": out,
                                      "timeout": EPISODES - captured - out})
                data.pop("tracking_rate", None)
                data.pop("capture_rate", None)
                path.write_text(json.dumps(data))
    return folder


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    pytest.importorskip("rliable")
    return _sweep(tmp_path_factory.mktemp("sweeps") / "study", SPEC, RATES)


# optional arms in a sweep of their own: one arm, two seeds, seed 1 not run
EXTRA = {**SPEC, "name": "study-extra", "grid": {"seed": [0, 1]},
         "arms": [{"name": "mptd3-value-fail", "algo": "mptd3",
                   "agent": {"grad_clip_mode": "value", "timeout_mode": "fail"}}]}


@pytest.fixture(scope="module")
def extra(study):
    return _sweep(study.parent / "study-extra", EXTRA, {"mptd3-value-fail-s0": (1.0, 0.92)})


def test_each_arm_gets_its_iqm_interval_and_seed_count(study):
    md = "\n".join(study_md(study, reps=500))
    assert "(4 of 6 trials done)" in md
    rows = {line.split(" | ")[0].strip("| "): line for line in md.splitlines() if line.startswith("| td3 |")
            or line.startswith("| mptd3-value |")}
    # two seeds: the IQM trims nothing, so it is the mean; the bootstrap interval lies within the two values
    cells = [c.strip() for c in rows["td3"].split(" | ")]
    assert cells[3].startswith("**60.0 %**") and cells[5].startswith("**92.0 %**")  # capture simple, complex
    assert cells[4].startswith("**95.0 %**") and cells[6].startswith("**100.0 %**")  # tracking: (0.9 + 1.0) / 2
    cells = [c.strip() for c in rows["mptd3-value"].split(" | ")]
    assert [c.split(" [")[0] for c in cells[3:7]] == ["**85.0 %**", "**97.5 %**", "**97.0 %**", "**100.0 %**"]
    simple_ci = rows["td3"].split("**60.0 %** [")[1].split("]")[0]
    low, high = (float(x) for x in simple_ci.split(", "))
    assert 50.0 <= low <= 60.0 <= high <= 70.0
    assert "2 of 3 (provisional)" in rows["td3"] and "grad_clip_mode=\"value\"" in rows["mptd3-value"]
    assert "> 97 % / > 94 %" in rows["td3"] and "> 99 % / > 98 %" in rows["mptd3-value"]


def test_probability_of_improvement_and_every_trial(study):
    md = study_md(study, reps=500)
    # capture: every mptd3-value seed beats every td3 seed on both maps: P = 1 exactly
    poi = [line for line in md if line.startswith(("| simple | capture | P(", "| complex | capture | P("))]
    assert len(poi) == 2 and all("mptd3-value > td3) | 1.00 |" in line for line in poi)
    # tracking on simple: mptd3-value {1.00, 0.95} against td3 {0.90, 1.00}: 1 + 0.5 (tie) + 1 + 0 of 4 pairs
    track = {line.split(" | ")[0].strip("| "): line.split(" | ") for line in md
             if line.startswith(("| simple | tracking | P(", "| complex | tracking | P("))}
    assert track["simple"][3] in ("0.62", "0.63")  # 0.625, printed to two places
    assert float(track["complex"][3]) == pytest.approx(0.5)  # all 1.0: every pair ties
    trials = [line for line in md if line.startswith("| `")]
    assert [t.split("`")[1] for t in trials] == ["td3-s0", "mptd3-value-s0", "td3-s1", "mptd3-value-s1"]
    assert "| `td3-s0` | 0 | 50.0 % / 90.0 % | 90.0 % / 100.0 % | 40.0 % / 10.0 % | 10.0 % / 0.0 % |" in trials[0]
    assert "`td3-s2`, `mptd3-value-s2`" in md[-2]
    assert not any("Against the paper" in line for line in md)  # two seeds each: no verdict yet


def test_no_finished_trial_no_section(tmp_path):
    assert study_md(tmp_path) == []
    (tmp_path / "sweep.json").write_text(json.dumps(SPEC))
    assert study_md(tmp_path) == []


def test_learning_curves_of_the_finished_trials_are_drawn_and_shown(study, tmp_path, monkeypatch):
    from uavsim.app.plots import study as study_plots
    from research.study_report import study_curves

    drawn = {}
    real = study_plots.plot_learning_curves

    def spy(curves, out, **kw):
        drawn["runs"] = sorted(Path(c).name for c in curves)
        return real(curves, out, **kw)

    monkeypatch.setattr(study_plots, "plot_learning_curves", spy)
    png = study_curves(study, tmp_path / "curves.png", reps=200)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert drawn["runs"] == sorted(RATES)  # the unfinished seed-2 trials are left out
    md = study_md(study, reps=200, figure="results/curves-study.png")
    at = md.index("![Training success of the study's arms: IQM over seeds with 95 % bands](results/curves-study.png)")
    assert next(i for i, l in enumerate(md) if l.startswith("| td3 |")) < at
    assert at < next(i for i, l in enumerate(md) if l.startswith("| simple | capture | P("))
    assert study_curves(tmp_path / "none", tmp_path / "x.png") is None


def test_paper_figures_as_fractions():
    from uavsim.app.sweep.arms import paper_threshold

    assert paper_threshold("> 99 %") == 0.99 and paper_threshold("99.8 %") == 0.998
    assert paper_threshold("> 94 %") == 0.94 and paper_threshold("–") is None


def test_verdicts_read_the_intervals_against_the_paper_and_the_baseline():
    from types import SimpleNamespace

    from uavsim.app.stats.intervals import Estimate
    from research.study_report import verdict_lines

    def arm(algo, n=3):
        return [SimpleNamespace(algo=algo)] * n

    by_arm = {"td3": arm("td3"), "a": arm("mptd3"), "b": arm("mptd3"), "c": arm("mptd3", n=2)}
    iqm = {  # (simple, complex) IQM intervals set by hand
        "td3": (Estimate(0.95, 0.93, 0.98), Estimate(0.96, 0.95, 0.97)),
        "a": (Estimate(0.995, 0.991, 0.998), Estimate(0.97, 0.96, 0.985)),   # simple above 99 %, complex spans 98 %
        "b": (Estimate(0.99, 0.985, 0.996), Estimate(0.97, 0.96, 0.975)),    # simple spans 99 %, complex below 98 %
        "c": (Estimate(1.0, 1.0, 1.0), Estimate(1.0, 1.0, 1.0))}
    stats = {task: {name: {"iqm": iqm[name][k]} for name in iqm} for k, (_, task) in enumerate(TASKS)}
    poi = {task: {("a", "td3"): Estimate(0.9, 0.6, 1.0), ("b", "td3"): Estimate(0.7, 0.3, 1.0),
                  ("c", "td3"): Estimate(1.0, 1.0, 1.0)} for _, task in TASKS}
    poi[TASKS[1][1]][("b", "td3")] = Estimate(0.1, 0.0, 0.4)
    lines = verdict_lines(by_arm, stats, poi, baseline="td3")
    rows = {line.split(" | ")[0].strip("| "): line.split(" | ") for line in lines if line.startswith("| ")}
    assert "c" not in rows  # two seeds: no verdict
    assert rows["td3"][1:3] == ["spans it (> 97 %)", "lies above it (> 94 %)"]
    assert rows["a"][1:4] == ["lies above it (> 99 %)", "spans it (> 98 %)", "better (P = 0.90 [0.60, 1.00])"]
    assert rows["b"][1:5] == ["spans it (> 99 %)", "lies below it (> 98 %)", "not separated (P = 0.70 [0.30, 1.00])",
                              "worse (P = 0.10 [0.00, 0.40]) |"]
    assert "By the capture rate, the paper is reproduced on simple (above its figure and better than td3): `a`." in lines
    assert lines[-1] == "By the capture rate, MPTD3 arms above the paper's figure on complex by their interval: none."
    del by_arm["a"]
    last = verdict_lines(by_arm, stats, poi, baseline="td3")[-3]
    assert last.startswith("By the capture rate, no MPTD3 arm with 3 seeds reproduces") \
        and "None is better than td3 on simple" in last
    poi[TASKS[0][1]][("b", "td3")] = Estimate(1.0, 1.0, 1.0)  # b now beats td3 on simple, still spans 99 %
    last = verdict_lines(by_arm, stats, poi, baseline="td3")[-3]
    assert "ordering on simple (better than td3) holds for `b`, none above the paper's figure by its interval" in last


def test_the_tracking_verdict_names_an_arm_that_follows_without_capturing_apart():
    from types import SimpleNamespace

    from uavsim.app.stats.intervals import Estimate
    from research.study_report import verdict_lines

    by_arm = {"td3": [SimpleNamespace(algo="td3")] * 3, "a": [SimpleNamespace(algo="mptd3")] * 3,
              "w": [SimpleNamespace(algo="mptd3")] * 3}
    above = Estimate(0.995, 0.992, 0.999)  # above 99 % and 98 %
    stats = {task: {"td3": {"iqm": Estimate(0.98, 0.975, 0.985)}, "a": {"iqm": above}, "w": {"iqm": above}}
             for _, task in TRACKING_TASKS}
    poi = {task: {("a", "td3"): Estimate(0.9, 0.7, 1.0), ("w", "td3"): Estimate(1.0, 1.0, 1.0)}
           for _, task in TRACKING_TASKS}
    lines = verdict_lines(by_arm, stats, poi, baseline="td3", tasks=TRACKING_TASKS, reading="tracking",
                          timeouts={"td3": 0.10, "a": 0.02, "w": 0.39})
    assert "read as **tracking rates**" in lines[1]
    assert "By the tracking rate, the paper is reproduced on simple (above its figure and better than td3): `a`." in lines
    assert any(ln.startswith("`w` (39.0 % of its simple tests end in a timeout) meets both too") for ln in lines)
    assert lines[-1] == "By the tracking rate, MPTD3 arms above the paper's figure on complex by their interval: `a`, `w`."


def test_how_each_arms_failed_tests_end_is_the_mean_over_its_seeds(study):
    md = study_md(study, reps=200)
    rows = [ln for ln in md[md.index("| arm (seeds) | simple | complex |"):] if "(mean of" in ln]
    # the fixture's timeouts are 1 - capture - out of bounds; no episode collides
    assert rows == ["| td3 (mean of 2) | 35.0 % / 5.0 % / 0.0 % | 8.0 % / 0.0 % / 0.0 % |",
                    "| mptd3-value (mean of 2) | 12.5 % / 2.5 % / 0.0 % | 3.0 % / 0.0 % / 0.0 % |"]


def test_arm_cell_reads_one_seed_several_seeds_and_no_rliable():
    from types import SimpleNamespace

    from uavsim.app.sweep.arms import arm_cell

    est = {"iqm": SimpleNamespace(point=0.964, low=0.939, high=0.988)}
    assert arm_cell(est, [0.939, 0.988]) == "96.4 % [93.9, 98.8]"
    assert arm_cell(est, [0.939, 0.988], bold=True) == "**96.4 %** [93.9, 98.8]"
    assert arm_cell({"iqm": SimpleNamespace(point=0.5, low=0.5, high=0.5)}, [0.5]) == "50.0 % (one seed)"
    assert arm_cell(None, [0.8, 0.9]) == "mean 85.0 %"  # rliable missing: (0.8 + 0.9) / 2
    assert arm_cell(None, []) == "–"


def test_optional_arms_join_the_study_without_moving_its_figures(study, extra):
    alone = study_md(study, reps=300)
    both = study_md([study, extra], reps=300, shown=["runs/sweeps/study", "runs/sweeps/study-extra"])
    assert both[0].endswith("(4 of 6 trials done; optional arms: 1 of 2)")
    assert "optional arms in `runs/sweeps/study-extra` (`tools/sweeps/study-extra.json`)" in both[2]
    # the main arms' cells and probabilities are those the main folder gives alone: their bootstrap
    # draws come first, the optional arm's after them
    main = [ln for ln in alone if ln.startswith(("| td3", "| mptd3-value |", "| simple | ", "| complex | "))]
    assert main and all(ln in both for ln in main)
    row = next(ln for ln in both if ln.startswith("| mptd3-value-fail |"))
    assert "1 of 2 (provisional)" in row and "100.0 % (one seed)" in row and "92.0 % (one seed)" in row
    assert "| mptd3-value-fail (1 seed) | 0.0 % / 0.0 % / 0.0 % | 8.0 % / 0.0 % / 0.0 % |" in both
    trials = [ln.split("`")[1] for ln in both if ln.startswith("| `")]
    assert trials == ["td3-s0", "mptd3-value-s0", "td3-s1", "mptd3-value-s1", "mptd3-value-fail-s0"]
    assert "`mptd3-value-s2`, `mptd3-value-fail-s1`" in both[-2]
    # a single seed pairs with nothing: no new probability of improvement
    assert not any("mptd3-value-fail >" in ln or "> mptd3-value-fail" in ln for ln in both)


def test_the_curves_read_every_folders_finished_trials_main_study_first(study, extra, tmp_path):
    from research.study_report import finished_dirs, study_curves

    assert [d.name for d in finished_dirs([study, extra])] == [
        "td3-s0", "mptd3-value-s0", "td3-s1", "mptd3-value-s1", "mptd3-value-fail-s0"]
    assert [d.parent for d in finished_dirs([study, extra])][-1] == extra and finished_dirs(study)[0].parent == study
    assert study_curves([tmp_path / "none", extra], tmp_path / "x.png") is None  # no main study, no curves
