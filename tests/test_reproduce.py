"""The reproduction's bookkeeping (research.reproduce, behind tools/reproduce.py) on a tiny run:
milestones and phases from metrics.csv by hand, evaluations redone only when the agent trained on, model cards, and the report."""
import csv
import json
import subprocess
import sys
from pathlib import Path

import pytest

from agents.metrics import METRICS_HEADER
from research import experiments, layout, report, reproduce
from uavsim.app.cli import main
from uavsim.app.zoo.cards import milestones

ROOT = Path(__file__).resolve().parent.parent

TINY = ["--set", "hidden_sizes=[16,16]", "--set", "batch_size=16", "--set", "learning_starts=50",
        "--no-progress", "--no-tensorboard", "--threads", "1"]


def _write_metrics(path: Path, outcomes: list[str], steps: list[int]) -> None:
    """A metrics.csv with the trainer's header; success_rate is the last-100 moving rate."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(METRICS_HEADER)
        total, window = 0, []
        for ep, (outcome, n) in enumerate(zip(outcomes, steps), start=1):
            total += n
            window = (window + [outcome == "captured"])[-100:]
            w.writerow([ep, n, total, 0.0, outcome, int(outcome == "captured"), sum(window) / len(window),
                        "", "", float(ep)])


def test_milestones_and_phases_by_hand(tmp_path):
    # 100 failures, then captures only: the last-100 rate reaches 0.90 at episode 190 and 0.95 at 195
    outcomes = ["timeout"] * 60 + ["out_of_bounds"] * 40 + ["captured"] * 200
    steps = [500] * 60 + [30] * 40 + [100] * 200
    metrics = tmp_path / "metrics.csv"
    _write_metrics(metrics, outcomes, steps)
    m = milestones(metrics)
    assert m[0.90]["episode"] == 190 and m[0.95]["episode"] == 195
    assert m[0.90]["total_steps"] == 60 * 500 + 40 * 30 + 90 * 100
    blocks = report.phases(metrics)  # blocks of 250: episodes 1-250 and 251-300
    assert [(b["first"], b["last"]) for b in blocks] == [(1, 250), (251, 300)]
    assert blocks[0]["success"] == pytest.approx(150 / 250) and blocks[0]["timeout"] == 60
    assert blocks[0]["out_of_bounds"] == 40 and blocks[0]["capture_steps"] == 100
    assert blocks[1]["success"] == 1.0 and blocks[1]["collision"] == 0


def test_never_reached_is_reported_as_none(tmp_path):
    metrics = tmp_path / "metrics.csv"
    _write_metrics(metrics, ["captured", "timeout"] * 100, [100] * 200)  # 50 % throughout
    assert milestones(metrics) == {0.90: None, 0.95: None}


@pytest.fixture
def repro_dirs(tmp_path, monkeypatch):
    for name, sub in (("RUNS", "runs"), ("RESULTS", "docs/results"), ("MODELS", "models"),
                      ("STUDY", "runs/sweeps/study"), ("STUDY_EXTRA", "runs/sweeps/study-extra")):
        (tmp_path / sub).mkdir(parents=True)
        monkeypatch.setattr(layout, name, tmp_path / sub)
    return tmp_path


def test_evaluate_export_report_on_a_tiny_run(repro_dirs, one_torch_thread, capsys):
    run = layout.run_dir("td3", 0)
    assert main(["train", "--algo", "td3", "--scenario", "simple", "--episodes", "100", "--max-steps", "120",
                 "--out", str(run), *TINY]) == 0
    assert reproduce.evaluate(["td3"], 0, episodes=2, threads=1, force=False) == 0
    evals = sorted(p.name for p in layout.RESULTS.glob("eval-*.json"))
    assert evals == ["eval-td3-s0-complex-noise.json", "eval-td3-s0-complex.json",
                     "eval-td3-s0-simple-noise.json", "eval-td3-s0-simple.json"]
    first = json.loads((layout.RESULTS / "eval-td3-s0-complex-noise.json").read_text())
    assert first["episodes"] == 2 and first["meta"]["noise"] is True and first["meta"]["scenario"] == "complex"
    assert len(first["per_episode"]["outcomes"]) == len(first["per_episode"]["steps"]) == 2
    assert sum(first["per_episode"]["steps"]) / 2 == first["mean_steps"]
    trained = first["meta"]["trained_episodes"]
    assert trained == sum(1 for _ in csv.DictReader((run / "metrics.csv").open())) >= 1

    capsys.readouterr()
    assert reproduce.evaluate(["td3"], 0, episodes=2, threads=1, force=False) == 0
    assert "$ uavsim evaluate" not in capsys.readouterr().out  # same agent: nothing to redo
    assert main(["train", "--resume", str(run), "--episodes", str(trained + 1), "--no-progress",
                 "--no-tensorboard"]) == 0
    assert reproduce.evaluate(["td3"], 0, episodes=2, threads=1, force=False) == 0
    assert capsys.readouterr().out.count("$ uavsim evaluate") == 4  # it trained on: tested anew
    assert json.loads((layout.RESULTS / "eval-td3-s0-simple.json").read_text())["meta"]["trained_episodes"] == trained + 1

    assert reproduce.export(["td3"], 0) == 0
    card = (layout.MODELS / "td3-simple" / "MODEL_CARD.md").read_text()
    assert (layout.MODELS / "td3-simple" / "actor.pt").exists()
    assert f"episodes: {trained + 1}" in card and "| complex + noise | 2 |" in card

    (layout.RESULTS / "flight-mptd3-simple.gif").write_bytes(b"GIF89a")  # a GIF from an earlier report
    assert reproduce.report(0, gifs=False) == 0
    md = (layout.RESULTS.parent / "RESULTS.md").read_text()
    assert "| td3 | complex | no |" in md and "> 94 %" in md  # the paper's figure beside ours
    assert "Beyond the paper" not in md  # no ablation trained
    assert f"{experiments.GIF_EPISODES} consecutive episodes from seed 7" in md


def test_ablations_are_opt_in_and_tested_on_their_own_maps():
    from uavsim.scenario import load_scenario

    def lidar(scenario):
        return load_scenario(str(ROOT / scenario) if scenario.endswith(".json") else scenario).lidar

    assert "mptd3-kT30" not in experiments.PAPER_EXPERIMENTS and "td3" in experiments.PAPER_EXPERIMENTS
    grid = layout.eval_grid("mptd3-kT30-walls")
    assert ("complex", "scenarios/complex-walls.json", True) in grid and len(grid) == 4
    for exp in experiments.EXPERIMENTS.values():  # every map loads, and tests use the training sensor
        assert all(lidar(scenario) == lidar(exp.scenario) for _, scenario in exp.test_maps)


def test_the_tool_script_runs_the_library_and_its_help_names_every_part():
    script = Path(__file__).resolve().parents[1] / "tools" / "reproduce.py"
    out = subprocess.run([sys.executable, str(script), "--help"], capture_output=True, text=True, check=True).stdout
    for part in reproduce.PARTS:
        assert f"  {part} " in out
    assert "about" in out.split("  all ")[1].split("\n")[0]  # what `all` costs


@pytest.mark.parametrize("algo, mode, said", [("mptd3", "norm", "gradient clipping by total norm at 0.5"),
                                               ("mptd3", "value", None), ("td3", None, None)])
def test_a_card_title_names_norm_clipping_the_first_reading(algo, mode, said):
    """The shipped reproduction runs clipped by total norm, where the default (the paper's words)
    clips by value: their cards' titles, and so `uavsim models`, must say which they used."""
    agent = {"grad_clip": 0.5} | ({"grad_clip_mode": mode} if mode else {})
    summary = {"episodes": 3, "total_steps": 30, "wall_time_s": 6.0, "final_success_rate": 1.0,
               "milestones": {"90%": None, "95%": None}}
    title = report.experiment_card(algo, 0, {"algo": algo, "agent_config": agent}, summary, {}).splitlines()[0]
    assert title.startswith(f"# {algo.upper()} pursuer, trained on the simple map")
    assert (said in title) if said else ("—" not in title and "clipping" not in title)
