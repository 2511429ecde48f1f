"""`uavsim train` then `uavsim evaluate` end to end with tiny budgets, and clear flag errors."""
import csv
import json
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from agents.metrics import METRICS_HEADER
from uavsim.app.cli import main

TINY = ["--set", "hidden_sizes=[32,32]", "--set", "batch_size=32", "--set", "learning_starts=100",
        "--no-progress", "--no-tensorboard", "--threads", "1"]


@pytest.fixture(autouse=True)
def _restore_threads():
    before = torch.get_num_threads()
    yield
    torch.set_num_threads(before)


def _metrics(run):
    with open(run / "metrics.csv", newline="") as f:
        return list(csv.reader(f))


def test_train_then_evaluate_pendulum(tmp_path, capsys):
    run = tmp_path / "pend"
    assert main(["train", "--algo", "td3", "--env", "Pendulum-v1", "--episodes", "2", "--seed", "1",
                 "--out", str(run), *TINY]) == 0
    rows = _metrics(run)
    assert tuple(rows[0]) == METRICS_HEADER and len(rows) == 3 and rows[-1][2] == "400"
    config = json.loads((run / "config.json").read_text())
    assert config["algo"] == "td3" and config["env_id"] == "Pendulum-v1" and config["agent_config"]["batch_size"] == 32
    out = tmp_path / "eval.json"
    assert main(["evaluate", str(run / "checkpoint.pt"), "--episodes", "2", "--out", str(out), "--threads", "1"]) == 0
    result = json.loads(out.read_text())
    assert result["episodes"] == 2 and result["timeout_rate"] == 1.0 and result["mean_steps"] == 200
    assert result["mean_path_length"] is None
    out = capsys.readouterr().out
    assert "capture rate" in out and "tracking rate" in out
    assert main(["train", "--resume", str(run), "--episodes", "3", "--no-progress", "--no-tensorboard"]) == 0
    assert [r[0] for r in _metrics(run)[1:]] == ["1", "2", "3"]


def test_train_then_evaluate_pursuit(tmp_path, capsys):
    pytest.importorskip("uavsim.env", reason="the pursuit env (uavsim.env) is not written yet")
    run = tmp_path / "uav"
    assert main(["train", "--algo", "mptd3", "--scenario", "simple", "--episodes", "500", "--max-steps", "300",
                 "--out", str(run), *TINY]) == 0
    rows = _metrics(run)
    assert rows[-1][2] == "300" or int(rows[-1][2]) <= 300
    assert {r[4] for r in rows[1:]} <= {"captured", "collision", "out_of_bounds", "timeout"}
    out = tmp_path / "eval.json"
    assert main(["evaluate", str(run / "checkpoint.pt"), "--scenario", "complex", "--episodes", "3", "--noise",
                 "--out", str(out), "--threads", "1"]) == 0
    result = json.loads(out.read_text())
    rates = result["success_rate"] + result["collision_rate"] + result["out_of_bounds_rate"] + result["timeout_rate"]
    assert result["episodes"] == 3 and rates == pytest.approx(1.0)
    assert result["mean_path_length"] is not None and result["meta"]["scenario"] == "complex"
    assert result["meta"]["noise"] is True
    assert "warning" not in capsys.readouterr().err  # same lidar as training: nothing to say
    walls = Path(__file__).resolve().parents[1] / "scenarios" / "complex-walls.json"
    assert main(["evaluate", str(run / "checkpoint.pt"), "--scenario", str(walls), "--episodes", "1",
                 "--out", str(tmp_path / "eval-walls.json"), "--threads", "1"]) == 0  # other settings: another file
    err = capsys.readouterr().err  # flown with the lidar it trained with: blind to the walls
    assert "warning" not in err and "with the settings it trained with: detect_walls=false" in err
    assert main(["evaluate", str(run / "checkpoint.pt"), "--scenario", str(walls), "--episodes", "1",
                 "--out", str(tmp_path / "eval-walls-on.json"), "--threads", "1", "--env-kwargs", "detect_walls=true"]) == 0
    err = capsys.readouterr().err  # asked for: flown so, with the warning
    assert "warning" in err and "detect_walls False -> True" in err and "(simple)" in err


def test_sensor_mismatch_names_each_lidar_difference():
    from uavsim.app.envs import sensor_mismatch
    from uavsim.scenario import load_scenario

    assert sensor_mismatch("simple", load_scenario("complex")) is None  # other obstacles, same sensor
    assert sensor_mismatch("simple", load_scenario("simple", noise=True)) is None  # noise is a test choice
    assert sensor_mismatch(None, load_scenario("simple", n_rays=5)) is None  # run does not say
    assert sensor_mismatch("no/such/map.json", load_scenario("simple", n_rays=5)) is None
    msg = sensor_mismatch("simple", load_scenario("simple", n_rays=5, lidar_range=20, fov_deg=180))
    assert "n_rays 9 -> 5" in msg and "range 15.0 -> 20" in msg and "fov_deg 360.0 -> 180" in msg
    assert "detect_walls" not in msg


@pytest.mark.parametrize("argv, message", [
    (["train", "--env", "Pendulum-v1", "--set", "lerning_rate=1"], "lerning_rate: unknown"),
    (["train", "--env", "Pendulum-v1", "--set", "gamma"], "--set 'gamma': expected key=value"),
    (["train", "--env", "Pendulum-v1", "--episodes", "0"], "--episodes: must be >= 1"),
    (["train", "--env", "Pendulum-v1", "--threads", "0"], "--threads: must be >= 1"),
    (["train", "--env", "Pendulum-v1", "--scenario", "simple"], "--scenario: only for"),
    (["train", "--env", "Pendulum-v1", "--noise"], "--noise: only for"),
    (["train", "--env", "NoSuchEnv-v9"], "--env NoSuchEnv-v9"),
    (["train", "--env", "Pendulum-v1", "--config", "/nonexistent.json"], "/nonexistent.json: cannot read"),
    (["evaluate", "/nonexistent.pt"], "/nonexistent.pt: cannot read: no such file"),
])
def test_bad_flags_name_the_flag(argv, message, capsys, tmp_path):
    if argv[0] == "train":
        argv = argv + ["--out", str(tmp_path / "r"), "--no-progress"]
    assert main(argv) == 2
    assert message in capsys.readouterr().err


def test_resume_errors(tmp_path, capsys):
    assert main(["train", "--resume", str(tmp_path / "none")]) == 2
    assert "no checkpoint to resume from" in capsys.readouterr().err
    (tmp_path / "bad").mkdir()
    (tmp_path / "bad" / "checkpoint.pt").write_bytes(b"garbage")
    assert main(["train", "--resume", str(tmp_path / "bad")]) == 2
    assert "checkpoint.pt: not a readable checkpoint" in capsys.readouterr().err
    assert main(["train", "--resume", str(tmp_path / "bad"), "--algo", "td3"]) == 2
    assert "--algo: cannot be changed when resuming" in capsys.readouterr().err


def test_entry_point_help_is_fast_and_lists_commands():
    out = subprocess.run([sys.executable, "-m", "uavsim", "train", "--help"], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0 and "--resume" in out.stdout and "--set" in out.stdout
    code = "import sys, uavsim.app.commands.train; print('torch' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", code], capture_output=True, text=True).stdout.strip() == "False"


def test_evaluate_noise_defaults_to_the_run_and_can_be_switched_off(tmp_path):
    pytest.importorskip("uavsim.env", reason="the pursuit env (uavsim.env) is not written yet")
    run = tmp_path / "noisy"
    assert main(["train", "--algo", "td3", "--scenario", "simple", "--noise", "--episodes", "1", "--max-steps", "50",
                 "--out", str(run), *TINY]) == 0
    results = {}
    for flags in ([], ["--no-noise"], ["--noise"]):
        out = tmp_path / f"eval{''.join(flags)}.json"
        assert main(["evaluate", str(run / "checkpoint.pt"), "--episodes", "2", "--out", str(out), "--threads", "1",
                     *flags]) == 0
        results[tuple(flags)] = json.loads(out.read_text())
    assert results[()]["meta"]["noise"] is True  # as trained
    assert results[("--no-noise",)]["meta"]["noise"] is False
    assert results[("--noise",)]["meta"]["noise"] is True
    # the same seeds, so only the noise differs: with it the (untrained) policy flies differently
    assert results[()]["mean_return"] == results[("--noise",)]["mean_return"]
    assert results[("--no-noise",)]["mean_return"] != results[("--noise",)]["mean_return"]


def test_evaluate_batched_and_sequential_give_the_same_numbers(tmp_path):
    model = Path(__file__).resolve().parents[1] / "models" / "mptd3-simple" / "actor.pt"
    out = {}
    for flags in ([], ["--sequential"], ["--workers", "2"]):
        path = tmp_path / f"e{len(out)}.json"
        assert main(["evaluate", str(model), "--episodes", "3", "--seed", "3", "--out", str(path), *flags]) == 0
        out[tuple(flags)] = json.loads(path.read_text())
    batched, sequential = out[()], out[("--sequential",)]
    assert batched["meta"]["seeding"] == sequential["meta"]["seeding"] == "per-episode seed+i"
    assert (batched["meta"]["evaluator"], sequential["meta"]["evaluator"]) == ("batched", "sequential")
    for result in (sequential, out[("--workers", "2")]):  # neither the path nor the processes change episodes
        for key in ("outcomes", "mean_steps", "mean_return", "mean_path_length"):
            assert result[key] == batched[key], key


def test_results_go_to_results_not_beside_the_model(tmp_path, monkeypatch):
    model = Path(__file__).resolve().parents[1] / "models" / "mptd3-simple" / "actor.pt"
    monkeypatch.chdir(tmp_path)
    assert main(["evaluate", str(model), "--episodes", "1", "--seed", "3", "--threads", "1"]) == 0
    (result,) = (tmp_path / "results").glob("eval-mptd3-simple-simple-s3-n1-*.json")  # + the settings' hash
    assert json.loads(result.read_text())["episodes"] == 1
    assert not list(model.parent.glob("eval-*.json"))


def _evaluations(run):
    with open(run / "evaluations.csv", newline="") as f:
        return list(csv.reader(f))


def test_train_with_evaluation_keeps_the_training_and_best_pt_evaluates_as_its_row(tmp_path, capsys):
    """--eval-every: rows in evaluations.csv, best.pt, TensorBoard curves; metrics.csv as without it."""
    tiny = [*TINY[:4], "--set", "learning_starts=40", "--set", "success_pool_size=5000",
            "--set", "failure_pool_size=5000", "--env-kwargs", "max_steps=60", "--no-progress", "--threads", "1"]
    run, plain = tmp_path / "eval", tmp_path / "plain"
    assert main(["train", "--episodes", "4", "--seed", "2", "--out", str(run), "--eval-every", "2",
                 "--eval-episodes", "2", "--eval-scenario", "complex", *tiny]) == 0
    assert main(["train", "--episodes", "4", "--seed", "2", "--out", str(plain), "--no-tensorboard", *tiny]) == 0
    assert [r[:-1] for r in _metrics(run)] == [r[:-1] for r in _metrics(plain)]  # all but wall_time
    rows = _evaluations(run)
    assert rows[0] == ["episode", "total_steps", "episodes", "success_rate", "tracking_rate", "mean_return",
                       "std_return", "mean_steps", "best"]
    assert [r[0] for r in rows[1:]] == ["2", "4"] and rows[1][-1] == "1"
    config = json.loads((run / "config.json").read_text())
    assert (config["eval_every"], config["eval_episodes"], config["eval_scenario"], config["eval_seed"]) == (
        2, 2, "complex", 1000000)
    best = [r for r in rows[1:] if r[-1] == "1"][-1]
    out = tmp_path / "best.json"
    assert main(["evaluate", str(run / "best.pt"), "--scenario", "complex", "--episodes", "2", "--seed", "1000000",
                 "--env-kwargs", "max_steps=60", "--out", str(out), "--threads", "1"]) == 0  # the training's settings
    result = json.loads(out.read_text())
    assert (result["success_rate"], result["mean_return"], result["mean_steps"]) == (
        float(best[3]), float(best[5]), float(best[7]))
    assert result["tracking_rate"] == pytest.approx(float(best[4]))
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    board = EventAccumulator(str(run / "tb"))
    board.Reload()
    assert {"eval/success_rate", "eval/tracking_rate", "eval/mean_return",
            "episode/success_rate"} <= set(board.Tags()["scalars"])
    assert [e.step for e in board.Scalars("eval/mean_return")] == [2, 4]
    assert [e.value for e in board.Scalars("eval/mean_return")] == pytest.approx([float(r[5]) for r in rows[1:]])
    assert [e.value for e in board.Scalars("eval/tracking_rate")] == pytest.approx([float(r[4]) for r in rows[1:]])


def test_a_resumed_run_keeps_its_evaluations(tmp_path, capsys):
    tiny = [*TINY[:4], "--set", "learning_starts=40", "--env-kwargs", "max_steps=60", "--no-progress",
            "--no-tensorboard", "--threads", "1"]
    flags = ["--seed", "1", "--eval-every", "2", "--eval-episodes", "2", "--algo", "td3"]
    full, part = tmp_path / "full", tmp_path / "part"
    assert main(["train", "--episodes", "6", "--out", str(full), *flags, *tiny]) == 0
    assert main(["train", "--episodes", "4", "--out", str(part), *flags, *tiny]) == 0
    assert [r[0] for r in _evaluations(part)[1:]] == ["2", "4"]
    assert main(["train", "--resume", str(part), "--episodes", "6", "--no-progress", "--no-tensorboard"]) == 0
    assert _evaluations(part) == _evaluations(full)
    assert main(["train", "--resume", str(part), "--eval-every", "3"]) == 2
    assert "--eval-every: cannot be changed when resuming" in capsys.readouterr().err


def test_evaluation_flags_without_evaluation_and_help(tmp_path, capsys):
    assert main(["train", "--eval-episodes", "3", "--out", str(tmp_path / "r"), "--no-progress"]) == 2
    assert "--eval-episodes: evaluation is off; turn it on with --eval-every N" in capsys.readouterr().err
    assert main(["train", "--env", "Pendulum-v1", "--eval-every", "1", "--eval-scenario", "complex",
                 "--out", str(tmp_path / "r"), "--no-progress"]) == 2
    assert "--eval-scenario: only for uavsim/Pursuit-v0" in capsys.readouterr().err
    assert main(["train", "--eval-every", "1", "--eval-scenario", "no-such-map", "--out", str(tmp_path / "r"),
                 "--no-progress"]) == 2
    assert "no-such-map" in capsys.readouterr().err
    assert not (tmp_path / "r").exists()
    with pytest.raises(SystemExit):
        main(["train", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "--eval-every N" in text and "default 0: never" in text and "off unless --eval-every N" in text
    assert "RUN/best.pt" in text and "--config runs/A/config.json" in text
