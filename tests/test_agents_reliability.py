"""Reliability, training side: every run folder resumable or restartable, one trainer per folder,
SIGTERM like Ctrl-C, a full or read-only disk and bad checkpoint files refused with a message."""
import csv
import errno
import json
import os
import signal
import socket
import subprocess
import sys
import textwrap
import time
import zipfile
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch

from agents import TD3, TD3Config, load_checkpoint, load_policy, save_checkpoint, train
from agents.checkpoint import CheckpointError, export_actor
from agents.fileio import StorageError, file_problem
from agents.rundir import RunLockedError
from agents.training import resume_run

pytestmark = pytest.mark.usefixtures("one_torch_thread")
ROOT = Path(__file__).resolve().parents[1]
FAST = ["--scenario", "simple", "--no-progress", "--no-tensorboard", "--set", "hidden_sizes=[16,16]",
        "--set", "learning_starts=400", "--set", "batch_size=32"]


def _pendulum(hidden=(16, 16), **config):
    env = gym.make("Pendulum-v1", max_episode_steps=50)
    cfg = TD3Config(hidden_sizes=hidden, learning_starts=60, batch_size=16, **config)
    return env, TD3(env.observation_space, env.action_space, cfg, seed=0)


def _train(out, episodes=3, **kw):
    env, agent = _pendulum()
    return train(env, agent, out, episodes=episodes, show_progress=False, tensorboard=False, **kw)


def _rows(out):
    with open(Path(out) / "metrics.csv", newline="") as f:
        return [r[:-1] for r in list(csv.reader(f))[1:]]  # without wall_time


def _uavsim(*args, **kw):
    return subprocess.run([sys.executable, "-m", "uavsim", "train", *args], cwd=ROOT, capture_output=True,
                          text=True, timeout=240, **kw)


def _wait_for(predicate, timeout=120.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(0.05)
    return False


# -- 1. a run killed before its first periodic checkpoint -----------------------------------
def test_a_new_run_is_resumable_before_its_first_episode(tmp_path):
    _train(tmp_path / "r", episodes=0)
    _, data = resume_run(tmp_path / "r")
    assert data["progress"]["episode"] == 0 and data["progress"]["total_steps"] == 0


def test_sigkill_of_uavsim_train_before_its_first_periodic_save_leaves_a_resumable_run(tmp_path):
    out = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-m", "uavsim", "train", "--out", str(out), "--episodes", "6",
                             "--checkpoint-every", "50", "--seed", "3", *FAST], cwd=ROOT,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        assert _wait_for(lambda: ((out / "metrics.csv").exists() and len(_rows(out)) >= 1) or proc.poll() is not None)
    finally:
        proc.kill()
        proc.wait()
    assert proc.returncode == -signal.SIGKILL, "the run finished before it could be killed"
    before = _rows(out)  # the episodes logged before the kill (their checkpoint: episode 0)
    resumed = _uavsim("--resume", str(out), "--no-progress", "--no-tensorboard")
    assert resumed.returncode == 0, resumed.stderr
    rows = _rows(out)
    assert [int(r[0]) for r in rows] == [1, 2, 3, 4, 5, 6] and rows[:len(before)] == before  # as if never killed


@pytest.mark.slow  # four CLI runs: about a minute on a loaded 2-core box
def test_sigkill_at_any_moment_leaves_a_run_resumable_or_restartable(tmp_path):
    out = tmp_path / "run"
    for delay in (0.5, 2.5):
        proc = subprocess.Popen([sys.executable, "-m", "uavsim", "train", "--out", str(out), "--episodes", "2",
                                 *FAST], cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        time.sleep(delay)
        proc.kill()
        proc.wait()
        if (out / "checkpoint.pt").exists():
            again = _uavsim("--resume", str(out), "--no-progress", "--no-tensorboard")
        else:
            again = _uavsim("--out", str(out), "--episodes", "2", *FAST)
        assert again.returncode == 0, (delay, again.stderr)
        assert len(_rows(out)) == 2 and not list(out.glob(".*.tmp"))
        for p in sorted(out.iterdir(), reverse=True):
            if p.is_dir():
                continue
            p.unlink()


def test_metrics_without_a_checkpoint_can_be_started_again(tmp_path):
    out = tmp_path / "r"
    out.mkdir()
    (out / "metrics.csv").write_text("episode,steps\n1,5\n")  # a run of the old code killed early
    (out / ".checkpoint.pt.x1y2.tmp").write_bytes(b"half a save")
    _train(out, episodes=2)
    assert len(_rows(out)) == 2 and not (out / ".checkpoint.pt.x1y2.tmp").exists()
    with pytest.raises(ValueError, match="already holds a run"):
        _train(out, episodes=2)


def test_resume_cleans_temp_files_of_a_killed_save(tmp_path):
    _train(tmp_path / "r", episodes=2)
    stale = tmp_path / "r" / ".checkpoint-replay-abc.npz.k3j4.tmp"
    stale.write_bytes(b"x")
    env, _ = _pendulum()
    agent, data = resume_run(tmp_path / "r")
    train(env, agent, tmp_path / "r", episodes=3, resume_data=data, show_progress=False, tensorboard=False)
    assert not stale.exists() and len(_rows(tmp_path / "r")) == 3


# -- 2. one trainer per run folder ----------------------------------------------------------
def test_a_locked_run_folder_is_refused_naming_the_holder(tmp_path):
    out = tmp_path / "r"
    holder = subprocess.Popen([sys.executable, "-c", textwrap.dedent(f"""
        import time
        from agents.rundir import RunDir
        with RunDir({str(out)!r}).locked():
            print("locked", flush=True)
            time.sleep(60)
        """)], cwd=ROOT, stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "locked"
        with pytest.raises(RunLockedError, match=rf"another process is training in this run folder "
                                                 rf"\(pid {holder.pid} on {socket.gethostname()}, since 20"):
            _train(out, episodes=1)
        assert not (out / "metrics.csv").exists() and not (out / "checkpoint.pt").exists()
    finally:
        holder.kill()
        holder.wait()
    _train(out, episodes=1)  # the lock dies with its holder
    assert len(_rows(out)) == 1


@pytest.mark.slow  # three CLI runs
def test_two_uavsim_train_resume_at_once_the_second_is_refused(tmp_path):
    out = tmp_path / "run"
    assert _uavsim("--out", str(out), "--episodes", "1", *FAST).returncode == 0
    first = subprocess.Popen([sys.executable, "-m", "uavsim", "train", "--resume", str(out), "--episodes", "400",
                              "--no-progress", "--no-tensorboard"], cwd=ROOT, stdout=subprocess.DEVNULL,
                             stderr=subprocess.PIPE, text=True)
    try:
        lock = out / ".train.lock"
        assert _wait_for(lambda: lock.exists() and f'"pid": {first.pid}' in lock.read_text())
        second = _uavsim("--resume", str(out), "--no-progress", "--no-tensorboard")
        assert second.returncode != 0 and "Traceback" not in second.stderr
        assert f"another process is training in this run folder (pid {first.pid}" in second.stderr
    finally:
        first.send_signal(signal.SIGINT)
        first.wait(timeout=120)
    episodes = [int(r[0]) for r in _rows(out)]
    assert episodes == list(range(1, len(episodes) + 1))
    _, data = resume_run(out)
    assert data["progress"]["episode"] == len(episodes)


# -- 7. SIGTERM is Ctrl-C --------------------------------------------------------------------
def test_sigterm_saves_and_reports_the_signal(tmp_path):
    out = tmp_path / "r"
    script = textwrap.dedent(f"""
        import sys
        import gymnasium as gym
        import torch
        from agents import TD3, TD3Config, train
        torch.set_num_threads(1)
        env = gym.make("Pendulum-v1", max_episode_steps=50)
        agent = TD3(env.observation_space, env.action_space, TD3Config(hidden_sizes=(16, 16), learning_starts=60,
                    batch_size=16), seed=0)
        result = train(env, agent, {str(out)!r}, episodes=100000, checkpoint_every=0, show_progress=False,
                       tensorboard=False)
        print(result.episodes, result.total_steps, flush=True)
        sys.exit(128 + result.signal if result.interrupted else 0)
        """)
    proc = subprocess.Popen([sys.executable, "-c", script], cwd=ROOT, stdout=subprocess.PIPE, text=True)
    assert _wait_for(lambda: len(_rows(out)) >= 3 if (out / "metrics.csv").exists() else False)
    proc.send_signal(signal.SIGTERM)
    stdout, _ = proc.communicate(timeout=60)
    assert proc.returncode == 143
    episodes, total_steps = map(int, stdout.split())
    rows = _rows(out)
    _, data = resume_run(out)
    assert data["progress"]["episode"] == episodes == len(rows)
    assert data["progress"]["total_steps"] == total_steps == sum(int(r[1]) for r in rows)  # item 8


def test_sigterm_to_uavsim_train_saves_and_exits_143(tmp_path):
    out = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-m", "uavsim", "train", "--out", str(out), "--episodes", "500",
                             "--checkpoint-every", "0", *FAST], cwd=ROOT, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)
    try:
        assert _wait_for(lambda: (out / "metrics.csv").exists() and len(_rows(out)) >= 2)
        proc.send_signal(signal.SIGTERM)
        _, stderr = proc.communicate(timeout=120)
    finally:
        proc.kill()
    assert proc.returncode == 143 and "Traceback" not in stderr and "resume with" in stderr, stderr
    rows = _rows(out)
    _, data = resume_run(out)
    assert data["progress"]["episode"] == len(rows) >= 2
    assert data["progress"]["total_steps"] == sum(int(r[1]) for r in rows)


# -- 8. bad checkpoint paths -------------------------------------------------------------------
def _alarm(seconds):
    def fail(*_):
        raise TimeoutError("hung")
    signal.signal(signal.SIGALRM, fail)
    signal.alarm(seconds)


def test_a_fifo_as_checkpoint_is_refused_without_hanging(tmp_path):
    fifo = tmp_path / "ckpt.pt"
    os.mkfifo(fifo)
    _alarm(10)
    try:
        for load in (load_policy, load_checkpoint):
            with pytest.raises(CheckpointError, match=r"ckpt.pt: cannot read: not a regular file \(a FIFO"):
                load(fifo)
    finally:
        signal.alarm(0)


def test_a_symlink_loop_is_reported_as_such(tmp_path):
    loop = tmp_path / "checkpoint.pt"
    os.symlink(loop, loop)
    with pytest.raises(CheckpointError, match="cannot read: a symbolic link loop"):
        load_policy(loop)
    with pytest.raises(CheckpointError, match="a symbolic link loop"):
        resume_run(tmp_path)
    os.symlink(tmp_path / "nowhere.pt", tmp_path / "dangling.pt")
    assert file_problem(tmp_path / "dangling.pt").startswith("a dangling symbolic link")
    assert file_problem(tmp_path) == "is a directory, not a file"


def test_no_checkpoint_to_resume_says_what_to_do(tmp_path):
    with pytest.raises(CheckpointError, match="no checkpoint to resume from .*start it again"):
        resume_run(tmp_path)


# -- 4. full or read-only disk, NaN weights, foreign files ----------------------------------
def test_a_full_disk_during_training_is_a_message_and_the_last_checkpoint_survives(tmp_path):
    out = tmp_path / "r"
    script = textwrap.dedent(f"""
        import resource, signal, sys
        import gymnasium as gym
        import torch
        from agents import TD3, TD3Config, train
        torch.set_num_threads(1)
        env = gym.make("Pendulum-v1", max_episode_steps=100)
        agent = TD3(env.observation_space, env.action_space, TD3Config(hidden_sizes=(16, 16), learning_starts=10**6,
                    batch_size=16), seed=0)
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # an over-limit write then fails with EFBIG, like ENOSPC
        resource.setrlimit(resource.RLIMIT_FSIZE, (45_000, 45_000))
        try:
            train(env, agent, {str(out)!r}, episodes=60, checkpoint_every=1, show_progress=False, tensorboard=False)
        except ValueError as exc:
            print(exc, file=sys.stderr)
            sys.exit(2)
        """)
    proc = subprocess.run([sys.executable, "-c", script], cwd=ROOT, capture_output=True, text=True, timeout=240)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stderr
    assert "cannot write (File too large; the file size limit was reached)" in proc.stderr
    assert "unexpected pos" not in proc.stderr
    agent, data = resume_run(out)  # the last good checkpoint and its replay
    assert 5 < data["progress"]["episode"] < 60 and not list(out.glob(".*.tmp"))
    assert len(agent.replay) == data["progress"]["total_steps"]


def test_a_read_only_disk_is_a_message(tmp_path, monkeypatch):
    import agents.fileio as fileio

    def refuse(*args, **kwargs):
        raise OSError(errno.EROFS, "Read-only file system", str(tmp_path / "r"))

    monkeypatch.setattr(fileio.tempfile, "mkstemp", refuse)
    with pytest.raises(StorageError, match=r"r: cannot write \(Read-only file system; the file system is read-only\)"):
        _train(tmp_path / "r", episodes=1)


def test_a_checkpoint_with_nan_weights_is_refused(tmp_path):
    env, agent = _pendulum()
    with torch.no_grad():
        next(agent.actor.parameters())[0, 0] = float("nan")
    save_checkpoint(tmp_path / "c.pt", agent, save_replay=False)
    for call in (load_policy, load_checkpoint, lambda p: export_actor(p, tmp_path / "a.pt")):
        with pytest.raises(CheckpointError, match=r"c.pt: actor weights 'net.0.weight' hold NaN or inf"):
            call(tmp_path / "c.pt")
    assert not (tmp_path / "a.pt").exists()


def test_an_sb3_zip_is_named(tmp_path):
    path = tmp_path / "ppo.zip"
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("data", json.dumps({"policy_class": "x"}))
        z.writestr("policy.pth", b"\0" * 10)
    with pytest.raises(CheckpointError, match="is a Stable-Baselines3 model zip"):
        load_policy(path)


# -- the kill campaign's checker (tools/fault_inject.py campaign): what it calls corrupt or lost --------
def _fault_inject():
    import importlib.util

    spec = importlib.util.spec_from_file_location("fault_inject", ROOT / "tools" / "fault_inject.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _evaluated_run(out, episodes, seed=5, agent=None, data=None):
    from agents.config import make_config
    from agents.evalcb import EvalSpec
    from agents.mptd3 import MPTD3
    from tests.test_agents_training import CONFIG, TinyEnv

    env = TinyEnv()
    agent = agent or MPTD3(env.observation_space, env.action_space, make_config("mptd3", CONFIG), seed=seed)
    train(env, agent, out, episodes=episodes, seed=seed, show_progress=False, tensorboard=False, checkpoint_every=1,
          run={"env_id": "Tiny"}, evaluation=EvalSpec(every=2, episodes=2, make_env=TinyEnv), resume_data=data)
    return out


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory):
    return _evaluated_run(tmp_path_factory.mktemp("fi") / "run", 6)


def _copy(run, tmp_path):
    import shutil

    return Path(shutil.copytree(run, tmp_path / "copy"))


def test_campaign_checker_passes_a_finished_run_and_names_each_kind_of_damage(finished_run, tmp_path):
    fi = _fault_inject()
    state = fi.check_run_files(finished_run, eval_every=2, final=True)
    assert state["corrupt"] == [] and state["lost"] == 0 and state["rows"] == 6 and state["checkpoint_episode"] == 6

    def damaged(edit, final=False):
        run = _copy(finished_run, tmp_path)
        edit(run)
        found = fi.check_run_files(run, eval_every=2, final=final)
        import shutil

        shutil.rmtree(run)
        return " | ".join(found["corrupt"]), found

    def lines(run, name):
        return (run / name).read_text().splitlines(keepends=True)

    assert "checkpoint.pt: " in damaged(lambda r: (r / "checkpoint.pt").write_bytes(
        (r / "checkpoint.pt").read_bytes()[:5000]))[0]
    assert "missing" in damaged(lambda r: next(r.glob("checkpoint-replay-*.npz")).unlink())[0]
    assert "not contiguous" in damaged(lambda r: (r / "metrics.csv").write_text(
        "".join(lines(r, "metrics.csv")[:4] + lines(r, "metrics.csv")[3:])))[0]  # a row twice
    assert "total_steps" in damaged(lambda r: (r / "metrics.csv").write_text(
        "".join(lines(r, "metrics.csv")).replace(lines(r, "metrics.csv")[3].split(",")[2] + ",", "99999,", 1)))[0]
    assert "fields, expected 10" in damaged(lambda r: (r / "metrics.csv").write_text(
        "".join(lines(r, "metrics.csv"))[:-20]))[0]  # a torn last row
    assert "rows do not parse" in damaged(lambda r: (r / "evaluations.csv").write_text(
        "".join(lines(r, "evaluations.csv"))[:-9]))[0]
    assert "header is" in damaged(lambda r: (r / "evaluations.csv").write_text("episode,success_rate\n"))[0]
    assert "config.json: does not parse" in damaged(lambda r: (r / "config.json").write_text('{"algo": '))[0]
    assert "best.pt: " in damaged(lambda r: (r / "best.pt").write_bytes(b"PK\x03\x04 not a torch file"))[0]
    text, found = damaged(lambda r: (r / ".checkpoint.pt.abc123.tmp").write_bytes(b"half"))
    assert text == "" and found["notes"] == ["temp file left by the kill: checkpoint"]  # after a kill: a note
    assert "temp files left after the last resume" in damaged(
        lambda r: (r / ".checkpoint.pt.abc123.tmp").write_bytes(b"half"), final=True)[0]


def test_campaign_checker_counts_the_episodes_a_resume_redoes(finished_run, tmp_path):
    """Metrics rows past the checkpoint: within the window after a kill, a problem beyond it."""
    import shutil

    fi = _fault_inject()
    early = _evaluated_run(tmp_path / "early", 3)
    run = _copy(finished_run, tmp_path)
    for p in run.glob("checkpoint*"):
        p.unlink()
    for p in early.glob("checkpoint*"):  # the checkpoint of episode 3 beside metrics of 6: a kill that lost 3
        shutil.copy(p, run / p.name)
    assert fi.check_run_files(run, eval_every=2, window=3)["lost_problem"] is None
    state = fi.check_run_files(run, eval_every=2, window=1)
    assert state["corrupt"] == [] and state["lost"] == 3 and state["checkpoint_episode"] == 3
    assert state["lost_problem"] == "3 finished episodes past the checkpoint (episode 3), window 1"


def test_campaign_comparison_finds_identical_runs_and_the_first_difference(finished_run, tmp_path):
    fi = _fault_inject()
    twin = _evaluated_run(tmp_path / "twin", 6)
    assert fi.compare_runs(twin, finished_run) is None  # same seed, same everything (wall time aside)
    other = _evaluated_run(tmp_path / "other", 6, seed=6)
    assert fi.compare_runs(other, finished_run).startswith("metrics.csv differs from episode 1")
    assert fi.same_state({"a": torch.ones(2), "b": [1, {"c": np.zeros(3)}]},
                         {"a": torch.ones(2), "b": [1, {"c": np.zeros(3)}]}) is None
    assert fi.same_state({"a": torch.ones(2), "b": [1, {"c": np.zeros(3)}]},
                         {"a": torch.ones(2), "b": [1, {"c": np.ones(3)}]}) == "/b[1]/c"


def test_campaign_hook_pauses_only_the_chosen_files_replace_and_marks_it(tmp_path):
    """The sitecustomize the campaign puts on a child's PYTHONPATH: markers before and after the
    rename of a matching file, none for others, and the files written as without it."""
    fi = _fault_inject()
    (tmp_path / "hook").mkdir()
    (tmp_path / "hook" / "sitecustomize.py").write_text(fi.HOOK)
    markers = tmp_path / "markers"
    markers.mkdir()
    code = ("from agents.fileio import atomic_write_text; import sys; "
            "atomic_write_text(sys.argv[1] + '/best.pt', 'new'); atomic_write_text(sys.argv[1] + '/other.csv', 'x')")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(tmp_path / "hook"), str(ROOT)]), FI_PAUSE_PATTERN="best.pt",
               FI_PAUSE_S="0.05", FI_MARKER_DIR=str(markers))
    proc = subprocess.run([sys.executable, "-c", code, str(tmp_path)], env=env, capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert sorted(m.split("-", 1)[1] for m in os.listdir(markers)) == ["1-post", "1-pre"]
    assert (tmp_path / "best.pt").read_text() == "new" and (tmp_path / "other.csv").read_text() == "x"
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]
