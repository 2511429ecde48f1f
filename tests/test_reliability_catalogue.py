"""The reliability catalogue (docs/RELIABILITY.md): every bad input and fault, as a user meets it.

Read top to bottom: ``CLI_CASES`` is the table of command lines -> the message fragment each must
print, run through the real dispatcher (``uavsim.app.cli.main``, what ``python -m uavsim`` runs)
in this process, and all of them again as real ``python -m uavsim`` subprocesses with ``-m slow``
(each imports torch: ~2 s of CPU apiece, minutes on a loaded 2-core box; two representative
cases run as subprocesses by default); ``SCENARIO_CASES`` the bad map files (through ``uavsim scenario check``,
``uavsim train`` and ``gym.make``); ``ENV_CASES`` the misuses of the env (``gym.make`` and the
raw env). For every case: a non-zero exit code (or the one documented exception), a message
naming the offending file or setting, no traceback, no hang (a subprocess timeout), and no input
damaged: every file given (checkpoints, run folders, result files) has the same bytes afterwards.
The last tests are the run-folder faults that need a second process: a lock held by another
trainer (item 2), SIGTERM (item 7) and what both leave behind (items 1 and 8).

Hostile files (pickle payloads, escaping links, zip bombs, 100k-deep JSON) for every kind of file a
user hands uavsim: tests/test_untrusted_files.py.

Deeper tests of each item live beside its code: tests/test_scenario_limits.py and
test_scenario_properties.py (items 3, 5, 6, scenario side), tests/test_env.py (items 6 and 8,
env side), tests/test_agents_reliability.py (items 1, 2, 4, 7, 8, training side).
"""
from __future__ import annotations

import csv
import hashlib
import json
import os
import re
import resource
import signal
import subprocess
import sys
import textwrap
import time
import zipfile
from pathlib import Path

import gymnasium as gym
import pytest

import uavsim
import uavsim.env
from uavsim.scenario import ScenarioError

ROOT = Path(__file__).resolve().parents[1]
ACTOR = ROOT / "models" / "mptd3-simple" / "actor.pt"
TIMEOUT = 120  # seconds: a hang fails the case (a case takes ~2-10 s: mostly importing torch)
TINY = ["--no-progress", "--no-tensorboard", "--set", "hidden_sizes=[16,16]"]

# --------------------------------------------------------------------------------------------
# The table: (its item in docs/RELIABILITY.md, case, argv with {placeholders} for the prepared files, message fragment)
# A fragment containing {file} asserts the message names the file (path-qualified).
CLI_CASES = [
    ("1", "resume-without-checkpoint", ["train", "--resume", "{metrics_only}"],
     "{metrics_only}/checkpoint.pt: no checkpoint to resume from"),
    ("2", "second-trainer-refused", ["train", "--resume", "{locked_run}", "--episodes", "3", "--no-progress",
                                     "--no-tensorboard"], "another process is training in this run folder (pid "),
    ("3", "train-on-a-map-that-hung", ["train", "--scenario", "{n_rays_map}", "--out", "{new_run}", *TINY],
     "{n_rays_map}: lidar.n_rays: must be <= 360, got 10000000"),
    # the map's 5 rays asked for explicitly: without it the agent is flown with the 9 it trained with
    ("4", "observation-size-differs", ["evaluate", str(ACTOR), "--scenario", "{r5}", "--episodes", "2",
                                       "--out", "{result}", "--env-kwargs", "n_rays=5"],
     f"{ACTOR}: the policy takes observations of 20 values, uavsim/Pursuit-v0 ({{r5}}) gives 16: the policy was "
     "trained with 9 lidar rays, the map has lidar.n_rays 5"),
    ("4", "record-a-pendulum-policy", ["record", "{pendulum}", "--out", "{gif}"],
     "{pendulum}: a policy trained on Pendulum-v1, not on uavsim/Pursuit-v0"),
    ("4", "record-nan-weights", ["record", "{nan}", "--out", "{gif}"],
     "{nan}: actor weights 'net.0.weight' hold NaN or inf"),
    ("4", "evaluate-nan-weights", ["evaluate", "{nan}", "--episodes", "2", "--out", "{result}"],
     "{nan}: actor weights 'net.0.weight' hold NaN or inf"),
    ("4", "sb3-zip", ["evaluate", "{sb3}", "--episodes", "2", "--out", "{result}"],
     "{sb3}: is a Stable-Baselines3 model zip"),
    ("4", "truncated-checkpoint", ["evaluate", "{truncated}", "--episodes", "2", "--out", "{result}"],
     "{truncated}: not a readable checkpoint (truncated or corrupt?)"),
    ("4", "full-disk-while-training", ["train", "--env", "Pendulum-v1", "--episodes", "3", "--out", "{full_disk_run}",
                                       *TINY], "{full_disk_run}: cannot write ("),
    ("8", "fifo-as-checkpoint", ["evaluate", "{fifo}", "--episodes", "2", "--out", "{result}"],
     "{fifo}: cannot read: not a regular file (a FIFO"),
    ("8", "symlink-loop-as-checkpoint", ["evaluate", "{loop}", "--episodes", "2", "--out", "{result}"],
     "{loop}: cannot read: a symbolic link loop"),
    ("8", "missing-checkpoint", ["evaluate", "{missing}", "--episodes", "2", "--out", "{result}"],
     "{missing}: cannot read: no such file"),
    ("8", "fifo-as-scenario", ["scenario", "check", "{fifo_map}"], "ERROR {fifo_map}: not a file (a FIFO"),
    ("3", "generator-failing-some-resets", ["scenario", "check", "--episodes", "40", "{g140}"],
     "ERROR {g140}: obstacle_generator: "),  # then "N of M sampled episodes failed (estimated failure rate"
]

# (case, map file text, JSON path the error must name) -- items 3, 4 (scenario side), 5, 6
SCENARIO_CASES = [
    ("n_rays", '{"lidar": {"n_rays": 10000000}}', "lidar.n_rays"),
    ("max_redraws", '{"evader": {"radius": 100, "max_redraws": 1000000000}}', "evader.max_redraws"),
    ("evader-cannot-move", '{"evader": {"radius": 100}}', "evader.radius"),
    ("spawn-separation", '{"episode": {"min_spawn_separation": 410}}', "episode.min_spawn_separation"),
    ("nesting-600", '{"description": ' + "[" * 600 + "]" * 600 + "}", "description" + "[0]" * 31),
    ("int-literal-1e400", '{"arena": {"width": 1' + "0" * 400 + "}}", "arena.width"),
    ("count-1e12", '{"obstacle_generator": {"count": 1000000000000, "radius_min": 1, "radius_max": 2}}',
     "obstacle_generator.count"),
    ("vx_max-1.7e308", '{"evader": {"vx_max": 1.7e308}}', "evader.vx_max"),
    ("non-overlap-1e6", '{"obstacle_generator": {"count": 1000000, "radius_min": 1, "radius_max": 2, '
     '"allow_overlap": false}}', "obstacle_generator.count"),
    ("non-overlap-area", '{"obstacle_generator": {"count": 2000, "radius_min": 5, "radius_max": 5, '
     '"allow_overlap": false}}', "obstacle_generator"),
    ("k_V-v_c-1e308", '{"reward": {"k_V": 1e308, "v_c": 1e308}}', "reward.v_c"),
    ("k_D-1e308", '{"reward": {"k_D": 1e308}}', "reward.k_D"),
]


G140 = ('{"obstacle_generator": {"count": 140, "radius_min": 10, "radius_max": 10, "allow_overlap": false, '
        '"per_episode": true}}')


def _zero(env):
    return env.action_space.sample() * 0


def _step_before_reset(raw):
    env = uavsim.env.PursuitEnv("simple") if raw else gym.make(uavsim.ENV_ID)
    env.step(_zero(env))


def _step_after_end(raw):
    env = uavsim.env.PursuitEnv("simple", max_steps=1) if raw else gym.make(uavsim.ENV_ID, max_steps=1)
    env.reset(seed=0)
    env.step(_zero(env))
    env.step(_zero(env))


def _unknown_reset_option(raw):
    env = uavsim.env.PursuitEnv("simple") if raw else gym.make(uavsim.ENV_ID)
    env.reset(seed=0, options={"bogus": 1})


def _render_size_zero(raw):
    if raw:
        uavsim.env.PursuitEnv("simple", render_mode="rgb_array", render_size=0)
    else:
        gym.make(uavsim.ENV_ID, render_mode="rgb_array", render_size=0)


def _resets_of_g140(raw):
    import tempfile

    with tempfile.NamedTemporaryFile("w", suffix=".json", delete=False) as f:
        f.write(G140)
    try:
        env = uavsim.env.PursuitEnv(f.name) if raw else gym.make(uavsim.ENV_ID, scenario=f.name)
        for seed in range(40):  # 5 of these 40 fail: a ScenarioError at once, never a hang
            start = time.perf_counter()
            env.reset(seed=seed)
            assert time.perf_counter() - start < 5.0
    finally:
        os.unlink(f.name)


# (item, case, action(raw: bool), exception, message regex) -- items 3 and 8, env side
ENV_CASES = [
    ("8", "step-before-reset", _step_before_reset, gym.error.ResetNeeded, r"before (calling env\.)?reset"),
    ("8", "step-after-the-end", _step_after_end, gym.error.ResetNeeded, "after the episode ended"),
    ("8", "unknown-reset-option", _unknown_reset_option, ValueError, r"unknown option\(s\) 'bogus'"),
    ("3", "reset-of-a-generator-that-cannot-place", _resets_of_g140, ScenarioError,
     r"obstacle_generator: could not place 140 non-overlapping circles .* lower count or radius_max"),
    ("8", "render-size-0", _render_size_zero, ValueError, "render_size must be a positive whole number"),
]


# --------------------------------------------------------------------------------------------
# prepared inputs
def _digest(path: Path) -> dict[str, str]:
    """sha256 of every regular file under ``path`` (or of ``path`` itself)."""
    if path.is_symlink() or not path.exists() or not (path.is_file() or path.is_dir()):
        return {}
    files = [path] if path.is_file() else sorted(p for p in path.rglob("*") if p.is_file() and not p.is_symlink())
    return {str(p.relative_to(path.parent)): hashlib.sha256(p.read_bytes()).hexdigest() for p in files}


def _pendulum_agent(torch_seed=0):
    from agents import TD3, TD3Config

    env = gym.make("Pendulum-v1")
    return TD3(env.observation_space, env.action_space, TD3Config(hidden_sizes=(16, 16)), seed=torch_seed)


def _prepare(d: Path) -> dict[str, Path]:
    import torch

    from agents import TD3, TD3Config, save_checkpoint

    f = {name: d / name for name in ("metrics_only", "locked_run", "new_run", "full_disk_run", "result", "gif",
                                     "missing")}
    f["result"] = d / "result.json"
    f["result"].write_text('{"kept": "a result from before"}\n')
    f["gif"] = d / "flight.gif"
    f["missing"] = d / "missing.pt"
    f["metrics_only"].mkdir()
    (f["metrics_only"] / "metrics.csv").write_text("episode,steps\n1,5\n")
    f["r5"] = d / "r5.json"
    f["r5"].write_text('{"lidar": {"n_rays": 5}}\n')
    f["g140"] = d / "g140.json"  # item 3: 140 non-overlapping circles of radius 10, redrawn per episode
    f["g140"].write_text(G140)
    f["n_rays_map"] = d / "n_rays.json"
    f["n_rays_map"].write_text(SCENARIO_CASES[0][1])
    f["pendulum"] = d / "pendulum.pt"
    save_checkpoint(f["pendulum"], _pendulum_agent(), run={"env_id": "Pendulum-v1"}, save_replay=False)
    env = gym.make(uavsim.ENV_ID)
    nan = TD3(env.observation_space, env.action_space, TD3Config(hidden_sizes=(16, 16)), seed=0)
    with torch.no_grad():
        next(nan.actor.parameters())[0, 0] = float("nan")
    f["nan"] = d / "nan.pt"
    save_checkpoint(f["nan"], nan, run={"env_id": uavsim.ENV_ID, "scenario": "simple"}, save_replay=False)
    f["sb3"] = d / "ppo_pendulum.zip"  # the layout of a Stable-Baselines3 save: data (JSON) + policy.pth
    with zipfile.ZipFile(f["sb3"], "w") as z:
        z.writestr("data", json.dumps({"policy_class": {":type:": "<class 'abc.ABCMeta'>"}}))
        z.writestr("policy.pth", b"\0" * 64)
        z.writestr("_stable_baselines3_version", "2.4.0")
    f["truncated"] = d / "truncated.pt"
    f["truncated"].write_bytes(ACTOR.read_bytes()[:3000])
    f["fifo"] = d / "fifo.pt"
    os.mkfifo(f["fifo"])
    f["fifo_map"] = d / "fifo.json"
    os.mkfifo(f["fifo_map"])
    f["loop"] = d / "loop.pt"
    os.symlink(f["loop"], f["loop"])
    # a real run (Pendulum, 1 episode) for the lock: the library call behind `uavsim train`
    from uavsim.app.training.runs import train_run

    train_run(env_id="Pendulum-v1", episodes=1, out=f["locked_run"], overrides=["hidden_sizes=[16,16]"],
              progress=False, tensorboard=False)
    return f


def _full_disk():  # in the child: writes past 4 kB fail with EFBIG, as ENOSPC would (the first checkpoint)
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    resource.setrlimit(resource.RLIMIT_FSIZE, (4096, 4096))


def _popen(argv, **kw):
    return subprocess.Popen([sys.executable, "-m", "uavsim", *argv], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, **kw)


def _run_all(commands: dict[str, tuple[list[str], object]], logs: Path, parallel: int | None = None) -> dict:
    """Run the commands, ``parallel`` at a time (default: one per CPU), output to files (no pipe
    can fill), each under its own ``TIMEOUT`` from its start; (exit code or None if it hung,
    stdout, stderr, seconds) per case."""
    parallel = parallel or max(2, os.cpu_count() or 2)
    waiting, running, results = list(commands.items()), {}, {}
    while waiting or running:
        while waiting and len(running) < parallel:
            case, (argv, preexec) = waiting.pop(0)
            out, err = open(logs / f"{case}.out", "w"), open(logs / f"{case}.err", "w")
            proc = subprocess.Popen([sys.executable, "-m", "uavsim", *argv], cwd=ROOT, stdout=out, stderr=err,
                                    stdin=subprocess.DEVNULL, preexec_fn=preexec)
            running[case] = (proc, time.monotonic(), out, err)
        for case, (proc, t0, out, err) in list(running.items()):
            hung = proc.poll() is None and time.monotonic() - t0 > TIMEOUT
            if proc.poll() is None and not hung:
                continue
            if hung:
                proc.kill()
                proc.wait()
            out.close()
            err.close()
            results[case] = (None if hung else proc.returncode, (logs / f"{case}.out").read_text(),
                             (logs / f"{case}.err").read_text(), time.monotonic() - t0)
            del running[case]
        time.sleep(0.05)
    return results


OUTPUTS = ("new_run", "full_disk_run", "gif")
"""Prepared paths that are outputs: they must not appear (a refused command writes nothing),
except the full-disk run, whose last checkpoint must load."""


@pytest.fixture(scope="module")
def prepared(tmp_path_factory):
    """The inputs of every case, and a process holding the lock of ``locked_run`` (item 2)."""
    d = tmp_path_factory.mktemp("catalogue")
    files = _prepare(d)
    maps = []
    for case, text, _ in SCENARIO_CASES:
        maps.append(d / f"{case}.json")
        maps[-1].write_text(text)
    holder = subprocess.Popen([sys.executable, "-c", textwrap.dedent(f"""
        import time
        from agents.rundir import RunDir
        with RunDir({str(files["locked_run"])!r}).locked():
            print("locked", flush=True)
            time.sleep(600)
        """)], cwd=ROOT, stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "locked"
        yield {"dir": d, "files": files, "maps": maps, "holder": holder}
    finally:
        holder.kill()
        holder.wait()


def _inputs(files):
    return {k: _digest(p) for k, p in files.items() if k not in OUTPUTS}


def _check_outcome(case, fragment, files, rc, out, err, before, after):
    assert rc is not None, f"hung: no exit within {TIMEOUT} s"
    _no_traceback(out, err)
    assert rc not in (0, None)
    expected = fragment.format(**files)
    if expected.startswith("ERROR "):  # uavsim scenario check: one line per file on stdout
        assert expected in out and err == "", f"{expected!r} not in stdout:\n{out[-2000:]}\n{err[-2000:]}"
    else:
        assert expected in err, f"{expected!r} not in stderr:\n{err[-2000:]}"
        assert err.strip().splitlines()[-1].startswith("uavsim"), "the last line is the message, not noise"
    changed = {k for k in before if before[k] != after[k]}
    assert not changed, f"inputs changed: {changed}"
    assert not files["new_run"].exists() and not files["gif"].exists()
    if case == "full-disk-while-training" and (files["full_disk_run"] / "checkpoint.pt").exists():
        from agents.training import resume_run  # the last checkpoint written before the disk filled loads

        resume_run(files["full_disk_run"])


class _Alarm:
    def __init__(self, seconds):
        self.seconds = seconds

    def __enter__(self):
        def hung(*_):
            raise TimeoutError(f"hung: no exit within {self.seconds} s")
        self.old = signal.signal(signal.SIGALRM, hung)
        signal.alarm(self.seconds)

    def __exit__(self, *exc):
        signal.alarm(0)
        signal.signal(signal.SIGALRM, self.old)


@pytest.mark.parametrize("item,case,argv,fragment", CLI_CASES, ids=[f"item{c[0]}-{c[1]}" for c in CLI_CASES])
def test_cli_case(prepared, capsys, monkeypatch, one_torch_thread, item, case, argv, fragment):
    """Through the real dispatcher (``uavsim.app.cli.main``, what ``python -m uavsim`` runs) in this
    process: any exception escaping it is the traceback a user would see. The full disk is an
    ENOSPC from the one atomic writer here (the subprocess tier below uses a real file-size limit)."""
    from uavsim.app.cli import main

    files = prepared["files"]
    if case == "full-disk-while-training":
        import errno

        import agents.fileio as fileio

        real = fileio.tempfile.mkstemp

        def full(*args, **kwargs):
            fd, name = real(*args, **kwargs)
            os.close(fd)
            os.unlink(name)
            raise OSError(errno.ENOSPC, "No space left on device", name)

        monkeypatch.setattr(fileio.tempfile, "mkstemp", full)
    before = _inputs(files)
    capsys.readouterr()
    with _Alarm(TIMEOUT):
        try:
            rc = main([a.format(**files) for a in argv])
        except SystemExit as exc:  # argparse
            rc = exc.code
    out, err = capsys.readouterr()
    if case == "full-disk-while-training":
        assert "cannot write (No space left on device" in err, err
        assert not (files["full_disk_run"] / "checkpoint.pt").exists()  # nothing could be written at all
        _no_traceback(out, err)
        assert rc == 2 and f"{files['full_disk_run']}" in err
        return
    _check_outcome(case, fragment, files, rc, out, err, before, _inputs(files))


@pytest.fixture(scope="module")
def subprocess_tier(prepared):
    """Every CLI case as a real ``python -m uavsim`` subprocess, one per CPU at a time."""
    files = prepared["files"]
    before = _inputs(files)
    started = time.monotonic()
    commands = {case: ([a.format(**files) for a in argv], _full_disk if case == "full-disk-while-training" else None)
                for _, case, argv, _ in CLI_CASES}
    commands["scenario-check"] = (["scenario", "check", "--episodes", "0", *map(str, prepared["maps"])], None)
    logs = prepared["dir"] / "logs"
    logs.mkdir(exist_ok=True)
    results = _run_all(commands, logs)
    return {"results": results, "before": before, "after": _inputs(files), "wall": time.monotonic() - started}


@pytest.mark.slow  # 15 processes importing torch, one per CPU at a time: minutes on a loaded 2-core box
@pytest.mark.parametrize("item,case,argv,fragment", CLI_CASES, ids=[f"item{c[0]}-{c[1]}" for c in CLI_CASES])
def test_cli_case_as_a_subprocess(prepared, subprocess_tier, item, case, argv, fragment):
    rc, out, err, _ = subprocess_tier["results"][case]
    _check_outcome(case, fragment, prepared["files"], rc, out, err, subprocess_tier["before"],
                   subprocess_tier["after"])


def _no_traceback(out, err):
    assert "Traceback" not in err and "Traceback" not in out, err[-2000:]


def test_a_bad_input_through_a_real_subprocess(prepared):
    """The exit code and stderr a user sees, end to end, for the two kinds of case (torch-free
    map check and a torch command); the whole table runs as subprocesses with -m slow."""
    files = prepared["files"]
    results = _run_all({"obs": (["evaluate", str(ACTOR), "--scenario", str(files["r5"]), "--episodes", "2",
                                 "--out", str(files["result"]), "--env-kwargs", "n_rays=5"], None),
                        "fifo": (["scenario", "check", str(files["fifo_map"])], None)}, prepared["dir"])
    rc, out, err, _ = results["obs"]
    _no_traceback(out, err)
    assert rc == 2 and err.startswith(f"uavsim: error: {ACTOR}: the policy takes observations of 20 values")
    rc, out, err, _ = results["fifo"]
    _no_traceback(out, err)
    assert rc == 1 and f"ERROR {files['fifo_map']}: " in out and "not a file (a FIFO" in out


def test_scenario_check_refuses_every_bad_map_with_its_json_path(prepared):
    run = subprocess.run([sys.executable, "-m", "uavsim", "scenario", "check", "--episodes", "0",
                          *map(str, prepared["maps"])], cwd=ROOT, capture_output=True, text=True, timeout=TIMEOUT)
    assert run.returncode == 1 and run.stderr == "", run.stderr
    lines = run.stdout.splitlines()
    assert len(lines) == len(SCENARIO_CASES)
    for line, file, (_, _, path) in zip(lines, prepared["maps"], SCENARIO_CASES):
        assert line.startswith(f"ERROR {file}: {path}: "), line


@pytest.mark.parametrize("case,text,path", SCENARIO_CASES, ids=[c[0] for c in SCENARIO_CASES])
def test_bad_map_through_gym_make(tmp_path, case, text, path):
    from uavsim.scenario import ScenarioError

    file = tmp_path / f"{case}.json"
    file.write_text(text)
    start = time.perf_counter()
    with pytest.raises(ScenarioError) as info:
        gym.make(uavsim.ENV_ID, scenario=str(file))
    assert time.perf_counter() - start < 5.0
    assert str(info.value).startswith(f"{file}: {path}"), str(info.value)


@pytest.mark.parametrize("raw", [False, True], ids=["gym.make", "raw-env"])
@pytest.mark.parametrize("item,case,action,exc,fragment", ENV_CASES, ids=[c[1] for c in ENV_CASES])
def test_env_misuse(raw, item, case, action, exc, fragment):
    with pytest.raises(exc) as info:
        action(raw)
    assert re.search(fragment, str(info.value)), str(info.value)


# --------------------------------------------------------------------------------------------
# run-folder faults that need a second process
def _rows(run: Path) -> list[list[str]]:
    with open(run / "metrics.csv", newline="") as f:
        return list(csv.reader(f))[1:]


def test_after_the_refused_second_trainer_the_run_resumes_and_stale_temp_files_go(prepared, capsys,
                                                                                  one_torch_thread):
    """Items 2 and 8: the refused trainer left the run intact; once the lock's holder is gone the
    run resumes to its budget, and the hidden .tmp of a killed save is removed."""
    from uavsim.app.cli import main

    run = prepared["files"]["locked_run"]
    prepared["holder"].kill()
    prepared["holder"].wait()
    stale = run / ".checkpoint.pt.abc123.tmp"
    stale.write_bytes(b"half a save")
    with _Alarm(TIMEOUT):
        rc = main(["train", "--resume", str(run), "--episodes", "2", "--no-progress", "--no-tensorboard"])
    out, err = capsys.readouterr()
    _no_traceback(out, err)
    assert rc == 0, err
    assert [int(r[0]) for r in _rows(run)] == [1, 2] and not stale.exists()


def test_sigterm_saves_exits_143_and_keeps_metrics_and_checkpoint_consistent(tmp_path):
    """Items 7 and 8: SIGTERM is Ctrl-C (save, exit 143); total_steps counts finished episodes only."""
    from agents.training import resume_run

    run = tmp_path / "run"
    proc = _popen(["train", "--env", "Pendulum-v1", "--episodes", "100000", "--checkpoint-every", "0",
                   "--out", str(run), *TINY])
    try:
        end = time.monotonic() + TIMEOUT
        while time.monotonic() < end and not ((run / "metrics.csv").exists() and len(_rows(run)) >= 2):
            assert proc.poll() is None, proc.communicate()[1]
            time.sleep(0.1)
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=TIMEOUT)
    finally:
        if proc.poll() is None:
            proc.kill()
    _no_traceback(out, err)
    assert proc.returncode == 143, err
    assert f"resume with: uavsim train --resume {run}" in err
    rows = _rows(run)
    _, data = resume_run(run)
    assert data["progress"]["episode"] == len(rows) == int(rows[-1][0])
    assert data["progress"]["total_steps"] == sum(int(r[1]) for r in rows)
