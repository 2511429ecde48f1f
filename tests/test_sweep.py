"""uavsim sweep: the sweep file's validation and trials, one trial without Ray, and whole sweeps on
Ray Tune in local mode (end to end; killed mid-sweep and resumed)."""
import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from uavsim.app.sweep import runner
from uavsim.app.sweep.model import SweepError, trial_scenario, agent_config
from uavsim.app.sweep.spec import load_sweep
from uavsim.app.sweep.trials import run_trial

ROOT = Path(__file__).resolve().parent.parent
TINY_AGENT = {"learning_starts": 20, "batch_size": 8, "hidden_sizes": [16, 16]}


def _ray_missing() -> str | None:
    try:
        import ray  # noqa: F401
        from ray import tune  # noqa: F401
    except ImportError as exc:
        return f"Ray Tune is not installed (the optional extra: pip install -e .[sweep]): {exc}"
    return None


needs_ray = pytest.mark.skipif(_ray_missing() is not None, reason=_ray_missing() or "")


def _spec(**changes):
    spec = {"name": "t", "episodes": 3, "checkpoint_every": 1, "tensorboard": False,
            "base": {"scenario": "simple", "env": {"max_steps": 40}, "agent": dict(TINY_AGENT)},
            "grid": {"algo": ["td3", "mptd3"], "seed": [0]}}
    spec.update(changes)
    return spec


def _write(tmp_path, spec, name="sweep.json"):
    path = tmp_path / name
    path.write_text(json.dumps(spec))
    return path


# --------------------------------------------------------------------------- the sweep file
def test_trials_cross_arms_with_the_grid_seeds_first_and_are_named_by_their_settings(tmp_path):
    spec = _spec(arms=[{"name": "td3", "algo": "td3"},
                       {"name": "mptd3-norm", "algo": "mptd3", "agent": {"grad_clip_mode": "norm"}}],
                 grid={"seed": [0, 1], "env": {"capture_radius": [5, 10]}})
    s = load_sweep(_write(tmp_path, spec))
    assert [t.name for t in s.trials] == [
        "td3-capture_radius5-s0", "mptd3-norm-capture_radius5-s0", "td3-capture_radius10-s0",
        "mptd3-norm-capture_radius10-s0", "td3-capture_radius5-s1", "mptd3-norm-capture_radius5-s1",
        "td3-capture_radius10-s1", "mptd3-norm-capture_radius10-s1"]
    t = s.trials[3]
    assert (t.algo, t.seed, t.arm) == ("mptd3", 0, "mptd3-norm-capture_radius10")
    assert t.env == {"max_steps": 40, "capture_radius": 10}
    assert t.agent == {**TINY_AGENT, "grad_clip_mode": "norm"}


def test_without_arms_the_algo_names_the_trial(tmp_path):
    s = load_sweep(_write(tmp_path, _spec(grid={"algo": ["td3", "mptd3"], "seed": [0, 1, 2],
                                                "agent": {"batch_size": [8, 16]}})))
    assert len(s.trials) == 12
    assert s.trials[0].name == "td3-batch_size8-s0" and s.trials[-1].name == "mptd3-batch_size16-s2"
    assert s.name == "t" and s.episodes == 3


def test_a_scenario_path_is_relative_to_the_sweep_file(tmp_path):
    (tmp_path / "maps").mkdir()
    (tmp_path / "maps" / "mine.json").write_text((ROOT / "scenarios" / "simple.json").read_text())
    s = load_sweep(_write(tmp_path, _spec(base={"scenario": "maps/mine.json", "agent": TINY_AGENT})))
    assert s.trials[0].scenario == str((tmp_path / "maps" / "mine.json").resolve())


@pytest.mark.parametrize("change, message", [
    ({"episodes": None}, r"sweep.json: episodes: missing \(the budget: episodes per trial\)"),
    ({"episodes": 0}, r"sweep.json: episodes: must be an integer >= 1, got 0"),
    ({"epsiodes": 3}, r"sweep.json: epsiodes: unknown key \(did you mean 'episodes'\?\)"),
    ({"grid": {"seed": []}}, r"sweep.json: grid.seed: empty list"),
    ({"grid": {"seed": 0}}, r"sweep.json: grid.seed: a grid axis must be a list"),
    ({"grid": {"agent": {"batch_size": []}}}, r"grid.agent.batch_size: empty list"),
    ({"grid": {"sed": [0]}}, r"grid.sed: unknown key \(did you mean 'seed'\?\)"),
    ({"grid": {"agent": {"batch_sise": [8]}}},
     r"sweep.json: grid.agent.batch_sise: unknown mptd3 config key \(did you mean 'batch_size'\?\)"),
    ({"grid": {"agent": {"batch_size": [8, -1]}}}, r"grid.agent.batch_size\[1\]: must be >= 1, got -1"),
    ({"arms": [{"name": "a", "algo": "td3", "agent": {"success_ratio": 0.5}}]},
     r"arms\[0\].agent.success_ratio: unknown td3 config key"),
    ({"grid": {"seed": ["a"]}}, r"grid.seed\[0\]: expected int"),
    ({"grid": {"env": {"capture_radus": [5]}}}, r"grid.env.capture_radus\[0\]: .*did you mean \"capture_radius\""),
    ({"grid": {"env": {"capture_radius": [5, -1]}}}, r"grid.env.capture_radius\[1\]: .*must be > 0"),
    ({"base": {"algo": "ppo"}}, r"base.algo: must be one of"),
    ({"base": {"scenario": "nosuch"}}, r"base.scenario: nosuch: no bundled scenario"),
    ({"arms": [{"name": "a", "seed": 1}]}, r"arms\[0\].seed: also a grid axis \(grid.seed\)"),
    ({"arms": [{"name": "a"}, {"algo": "td3"}]}, r"arms\[1\].name: missing"),
    ({"arms": [{"name": "a"}, {"name": "a"}]}, r"arms: two trials get the same folder name 'a-s0'"),
    ({"arms": []}, r"arms: must be a non-empty list"),
    ({"evaluate": {"scenarios": []}}, r"evaluate.scenarios: must be a non-empty list"),
    ({"resources": {"cpus_per_trial": 0}}, r"resources.cpus_per_trial: must be a number > 0"),
    ({"name": "a/b"}, r"name: must be a folder name"),
])
def test_bad_sweep_files_name_the_file_and_the_json_path(tmp_path, change, message):
    spec = _spec(grid={"seed": [0]})
    for key, value in change.items():
        if value is None:
            spec.pop(key)
        else:
            spec[key] = value
    with pytest.raises(SweepError, match=message):
        load_sweep(_write(tmp_path, spec))


def test_unreadable_sweep_files(tmp_path):
    with pytest.raises(SweepError, match="missing.json: cannot read"):
        load_sweep(tmp_path / "missing.json")
    (tmp_path / "bad.json").write_text("{\n  'x': 1}")
    with pytest.raises(SweepError, match=r"bad.json:2:3: not valid JSON"):
        load_sweep(tmp_path / "bad.json")


def test_the_shipped_sweep_files_are_valid():
    files = sorted((ROOT / "tools" / "sweeps").glob("*.json"))
    assert files, "tools/sweeps/*.json missing"
    for path in files:
        s = load_sweep(path)
        assert s.trials, path


def test_the_study_grid():
    study = load_sweep(ROOT / "tools" / "sweeps" / "study.json")
    assert study.episodes == 2000 and {t.seed for t in study.trials} == {0, 1, 2}
    assert {t.arm for t in study.trials} >= {"td3", "mptd3-value", "mptd3-norm", "mptd3-value-fail"}
    assert all(t.scenario == "simple" for t in study.trials)
    fail = next(t for t in study.trials if t.arm == "mptd3-value-fail")
    assert agent_config(fail, trial_scenario(fail)).timeout_penalty == 10.0  # the simple map's k_T
    extra = load_sweep(ROOT / "tools" / "sweeps" / "study-extra.json")
    walls = next(t for t in extra.trials if t.arm == "mptd3-value-walls")
    assert trial_scenario(walls).lidar.detect_walls and trial_scenario(walls).reward.k_T == 10


def test_importing_the_sweep_command_does_not_import_ray():
    code = ("import sys; import uavsim.app.sweep, uavsim.app.stats.report; from uavsim.app.cli import build_parser; "
            "build_parser(); "
            "print(sorted(m for m in ('ray', 'rliable', 'matplotlib') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT)
    assert out.stdout.strip() == "[]"


def test_timeout_mode_fail_learns_minus_k_T_of_the_trials_scenario(tmp_path):
    spec = _spec(grid={"seed": [0]}, arms=[{"name": "fail", "agent": {"timeout_mode": "fail"}, "env": {"k_T": 7}}])
    (t,) = load_sweep(_write(tmp_path, spec)).trials
    config = agent_config(t, trial_scenario(t))
    assert (config.timeout_mode, config.timeout_penalty) == ("fail", 7.0)


def test_the_command_checks_a_file_and_its_arguments(tmp_path, capsys):
    path = _write(tmp_path, _spec())
    assert _run_cli([str(path), "--check"]) == 0
    out = capsys.readouterr().out
    assert "2 trials of 3 episodes" in out and "td3-s0" in out and "mptd3-s0" in out
    assert _run_cli([]) == 2
    assert "give exactly one of SWEEP.json, --resume DIR, --report DIR" in capsys.readouterr().err
    assert _run_cli([str(path), "--resume", str(tmp_path)]) == 2
    assert _run_cli(["--resume", str(tmp_path)]) == 2  # a sweep file is not a sweep folder
    assert "no sweep.json and launch.json there" in capsys.readouterr().err
    (tmp_path / "bad.json").write_text(json.dumps(_spec(grid={"seed": []})))
    assert _run_cli([str(tmp_path / "bad.json"), "--check"]) == 2
    assert "grid.seed: empty list" in capsys.readouterr().err


# --------------------------------------------------------------------------- one trial, no Ray
def _episodes(run_dir: Path) -> list[int]:
    with (run_dir / "metrics.csv").open(newline="") as fh:
        return [int(r["episode"]) for r in csv.DictReader(fh)]


def test_a_trial_resumes_from_its_checkpoint_and_a_folder_without_one_starts_over(tmp_path, one_torch_thread):
    s = load_sweep(_write(tmp_path, _spec(grid={"seed": [0]})))
    (t,) = s.trials
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    (run_dir / "metrics.csv").write_text("episode\n1\n")  # killed before its first checkpoint
    reported = []
    run_trial(t, run_dir, episodes=2, checkpoint_every=1, tensorboard=False, report=reported.append, threads=None)
    assert _episodes(run_dir) == [1, 2] and [m["episode"] for m in reported] == [1, 2]
    config = json.loads((run_dir / "config.json").read_text())
    assert config["env_settings"] == {"max_steps": 40} and config["agent_config"]["batch_size"] == 8
    assert config["scenario"] == "simple" and config["scenario_dict"]["episode"]["max_steps"] == 40
    final = run_trial(t, run_dir, episodes=4, checkpoint_every=1, tensorboard=False, report=reported.append,
                      threads=None)
    assert _episodes(run_dir) == [1, 2, 3, 4] and [m["episode"] for m in reported] == [1, 2, 3, 4]
    assert final["episode"] == 4


def test_a_trials_env_settings_hold_in_its_tests(tmp_path, one_torch_thread):
    # an arm whose lidar sees the walls is tested with walls visible on each test map, as it trained
    spec = _spec(grid={"seed": [0]}, episodes=1, evaluate={"scenarios": ["simple", "complex"], "episodes": 2})
    spec["base"]["env"] = {"max_steps": 40, "detect_walls": True}
    s = load_sweep(_write(tmp_path, spec))
    (t,) = s.trials
    run_trial(t, tmp_path / "run", episodes=1, checkpoint_every=1, evaluate=s.evaluate, tensorboard=False,
              threads=None)
    for scenario in ("simple", "complex"):
        result = json.loads((tmp_path / "run" / f"eval-{scenario}-s12345.json").read_text())
        assert result["meta"]["env_settings"] == {"max_steps": 40, "detect_walls": True}
        assert result["meta"]["scenario"] == scenario and result["mean_steps"] <= 40
        assert result["meta"]["checkpoint"] == "checkpoint.pt"  # beside it, in the run folder: no machine's path


def test_a_finished_trial_copied_from_git_counts_as_finished_whatever_its_file_times(tmp_path, one_torch_thread):
    from uavsim.app.sweep.summary import trial_finished

    spec = _spec(grid={"seed": [0]}, episodes=2, evaluate={"scenarios": ["simple"], "episodes": 2})
    s = load_sweep(_write(tmp_path, spec))
    (t,) = s.trials
    run_dir = tmp_path / "t" / t.name
    run_trial(t, run_dir, episodes=2, checkpoint_every=1, evaluate=s.evaluate, tensorboard=False, threads=None)
    assert trial_finished(run_dir, s)
    ckpt = run_dir / "checkpoint.pt"
    os.utime(ckpt, ns=(1, 1))  # a checkout wrote the checkpoint before metrics.csv
    assert trial_finished(run_dir, s)
    (run_dir / "eval-simple-s12345.json").unlink()  # not tested yet: the checkpoint's age decides again
    assert not trial_finished(run_dir, s)


# --------------------------------------------------------------------------- whole sweeps on Ray Tune
def _run_cli(argv):
    from uavsim.app.cli import main

    return main(["sweep", *argv])


@needs_ray
def test_sweep_end_to_end_in_local_mode(tmp_path, monkeypatch, one_torch_thread):
    """2 trials x 3 episodes, with a 2-episode test of each, then the report across them."""
    monkeypatch.chdir(tmp_path)
    path = _write(tmp_path, _spec(evaluate={"scenarios": ["simple"], "episodes": 2}))
    assert _run_cli([str(path), "--num-cpus", "2", "--quiet"]) == 0
    out = tmp_path / "runs" / "sweeps" / "t"
    for name in ("td3-s0", "mptd3-s0"):
        run = out / name
        assert _episodes(run) == [1, 2, 3]
        assert (run / "checkpoint.pt").exists()
        config = json.loads((run / "config.json").read_text())
        assert config["sweep"] == {"name": "t", "trial": name, "arm": name[:-3]} and config["episodes"] == 3
        assert json.loads((run / "eval-simple-s12345.json").read_text())["episodes"] == 2
        # every episode reached Tune
        results = [json.loads(line) for line in (out / "tune" / name / "result.json").read_text().splitlines()]
        assert [r["episode"] for r in results if not r.get("done")] == [1, 2, 3]
    rows = list(csv.DictReader((out / "summary.csv").open()))
    assert [(r["trial"], r["status"], r["episodes"]) for r in rows] == [("td3-s0", "done", "3"),
                                                                        ("mptd3-s0", "done", "3")]
    assert "test_simple-s12345" in rows[0]
    assert "2 of 2 trials done" in (out / "summary.md").read_text()
    assert _run_cli([str(path), "--num-cpus", "2"]) == 2  # the folder holds it: resume, not rerun

    pytest.importorskip("rliable")
    assert _run_cli(["--report", str(out), "--reps", "100"]) == 0
    stats = json.loads((out / "report" / "stats.json").read_text())
    assert set(stats["arms"]) == {"td3", "mptd3"} and "test:simple-s12345" in stats["tasks"]


def test_only_selects_trials_by_name_and_names_an_unknown_one(tmp_path):
    sweep = load_sweep(_spec(grid={"algo": ["td3", "mptd3"], "seed": [0, 1]}))
    assert [t.name for t in runner.select_trials(sweep, ["mptd3-s1", "td3-s0"])] == ["td3-s0", "mptd3-s1"]
    assert len(runner.select_trials(sweep, None)) == 4
    with pytest.raises(SweepError, match=r"--only mptd3-s3: no such trial in sweep 't'; did you mean mptd3-s"):
        runner.select_trials(sweep, ["mptd3-s3"])


@needs_ray
def test_only_runs_the_chosen_trial_and_a_resume_runs_the_rest(tmp_path, monkeypatch, one_torch_thread):
    monkeypatch.chdir(tmp_path)
    path = _write(tmp_path, _spec(episodes=2))
    assert _run_cli([str(path), "--num-cpus", "1", "--quiet", "--only", "mptd3-s0"]) == 0
    out = tmp_path / "runs" / "sweeps" / "t"
    assert _episodes(out / "mptd3-s0") == [1, 2] and not (out / "td3-s0").exists()
    rows = {r["trial"]: r["status"] for r in csv.DictReader((out / "summary.csv").open())}
    assert rows["mptd3-s0"] == "done" and rows["td3-s0"] != "done"
    assert _run_cli(["--resume", str(out), "--num-cpus", "1", "--quiet"]) == 0  # the rest; mptd3-s0 not rerun
    assert _episodes(out / "td3-s0") == [1, 2] and _episodes(out / "mptd3-s0") == [1, 2]


@needs_ray
@pytest.mark.slow  # two Ray sessions: about 90 s on the shared 2-core box
def test_a_sweep_killed_mid_trial_resumes_and_every_trial_finishes_once(tmp_path):
    """SIGKILL the driver once a trial has checkpointed; resume; no episode lost before that
    checkpoint is retrained, no metrics row is duplicated, every trial finishes."""
    spec = _spec(name="r", episodes=8, checkpoint_every=2, grid={"seed": [0, 1]},
                 base={"scenario": "simple", "env": {"max_steps": 150}, "agent": TINY_AGENT})
    path = _write(tmp_path, spec)
    out = tmp_path / "runs" / "sweeps" / "r"
    driver = ("import sys; from uavsim.app.sweep import run_sweep, resume_sweep; "
              "(resume_sweep(sys.argv[2], num_cpus=2, verbose=0) if sys.argv[1] == 'resume' "
              "else run_sweep(sys.argv[2], root=sys.argv[3], num_cpus=2, verbose=0))")
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen([sys.executable, "-c", driver, "run", str(path), str(out.parent)], cwd=tmp_path,
                            env=env, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 240
        while (first := _trial_at(out, 3)) is None:  # episode 3 written: the checkpoint of episode 2 is saved
            assert proc.poll() is None, f"the sweep ended early: {proc.stderr.read().decode()[-3000:]}"
            assert time.monotonic() < deadline, "no trial reached episode 3 within 240 s"
            time.sleep(0.05)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
    finally:
        _kill_group(proc.pid)  # the Ray processes this driver started: as if the machine stopped
    kept = _rows(first)[:2]  # the first checkpoint was at episode 2: those rows must survive as they are
    assert len(kept) == 2
    assert not all((out / n / "metrics.csv").exists() and _episodes(out / n)[-1:] == [8] for n in ("mptd3-s0", "mptd3-s1"))

    resumed = subprocess.run([sys.executable, "-c", driver, "resume", str(out)], cwd=tmp_path, env=env,
                             capture_output=True, text=True, timeout=300)
    assert resumed.returncode == 0, resumed.stderr[-3000:]
    for name in ("mptd3-s0", "mptd3-s1"):
        assert _episodes(out / name) == list(range(1, 9)), name
    assert _rows(first)[:2] == kept  # same wall_time: kept from before the kill, not retrained
    rows = list(csv.DictReader((out / "summary.csv").open()))
    assert [r["status"] for r in rows] == ["done", "done"]


def _trial_at(out: Path, episodes: int) -> Path | None:
    for metrics in out.glob("*/metrics.csv"):
        if len(metrics.read_text().splitlines()) > episodes:
            return metrics.parent
    return None


def _rows(run_dir: Path) -> list[str]:
    return (run_dir / "metrics.csv").read_text().splitlines()[1:]


def _kill_group(pgid: int) -> None:
    try:
        os.killpg(pgid, signal.SIGKILL)
    except ProcessLookupError:
        return
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:
        try:
            os.killpg(pgid, 0)
        except ProcessLookupError:
            return
        time.sleep(0.1)
