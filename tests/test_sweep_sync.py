"""tools/sweep_sync.py: a sweep's live folder outside the checkout; only finished trials' result
files (never replay pools or TensorBoard) are collected into the committed folder."""
import importlib.util
import json
from pathlib import Path

from uavsim.app.sweep.spec import load_sweep
from uavsim.app.sweep.trials import run_trial

ROOT = Path(__file__).resolve().parent.parent
spec_ = importlib.util.spec_from_file_location("sweep_sync", ROOT / "tools" / "sweep_sync.py")
sync = importlib.util.module_from_spec(spec_)
spec_.loader.exec_module(sync)

SPEC = {"name": "t", "episodes": 2, "checkpoint_every": 1, "tensorboard": False,
        "base": {"scenario": "simple", "env": {"max_steps": 30},
                 "agent": {"learning_starts": 20, "batch_size": 8, "hidden_sizes": [16, 16]}},
        "grid": {"algo": ["td3"], "seed": [0, 1]},
        "evaluate": {"scenarios": ["simple"], "episodes": 2}}


def _live(tmp_path):
    live = tmp_path / "live" / "t"
    live.mkdir(parents=True)
    (live / "sweep.json").write_text(json.dumps(SPEC))
    s = load_sweep(live / "sweep.json")
    done, partial = s.trials
    run_trial(done, live / done.name, episodes=2, checkpoint_every=1, evaluate=s.evaluate,
              tensorboard=True, threads=None)
    run_trial(partial, live / partial.name, episodes=1, checkpoint_every=1, evaluate=None,
              tensorboard=False, threads=None)
    return live, done.name, partial.name


def test_collect_copies_finished_trials_result_files_only(tmp_path, one_torch_thread, capsys):
    live, done, partial = _live(tmp_path)
    assert sync.trial_state(live) == {done: "done", partial: "partial"}
    assert list((live / done).glob("*-replay-*.npz")) and (live / done / "tb").is_dir()
    committed = tmp_path / "repo" / "t"
    assert sync.collect(committed, live) == 0
    names = sorted(p.name for p in (committed / done).iterdir())
    assert names == ["checkpoint.pt", "config.json", "eval-simple-s12345.json", "metrics.csv"]
    assert not (committed / partial).exists()
    assert not list(committed.rglob("*.npz")) and not list(committed.rglob("tb"))
    assert (committed / done / "metrics.csv").read_bytes() == (live / done / "metrics.csv").read_bytes()
    assert sync.trial_state(committed) == {done: "done", partial: "absent"}
    assert "1 of 2 trials done" in (committed / "summary.md").read_text()
    # collecting again copies nothing new
    capsys.readouterr()
    sync.collect(committed, live)
    assert "0 trial files copied" in capsys.readouterr().out


def test_start_seeds_a_missing_live_folder_and_runs_only_unfinished_trials(tmp_path, one_torch_thread, capsys):
    live, done, partial = _live(tmp_path)
    committed = tmp_path / "repo" / "t"
    sync.collect(committed, live)
    fresh = tmp_path / "new-machine" / "t"
    capsys.readouterr()
    assert sync.start(committed, fresh, dry_run=True) == 0
    out = capsys.readouterr().out
    assert (fresh / done / "checkpoint.pt").exists()
    assert f"--only {partial} --quiet" in out and f"--only {done}" not in out
    assert sync.sweep_running(fresh) == []


def test_status_shows_a_partial_trials_episode_rate_and_eta(tmp_path):
    """Rate over the last 10 min of the trial's own clock; ETA from the last 100 episodes' mean length, or
    from the env steps a finished seed of the same arm took from this episode on."""
    run = tmp_path / "trial"
    run.mkdir()
    lines = ["episode,steps,total_steps,return,outcome,success,success_rate,critic_loss,actor_loss,wall_time"]
    total = 0
    for ep in range(1, 201):  # 200 episodes of 50 steps, one every 10 s: 5 steps/s
        total += 50
        lines.append(f"{ep},50,{total},1.0,captured,1,1.0,0.1,-0.1,{ep * 10.0}")
    (run / "metrics.csv").write_text("\n".join(lines) + "\n")
    text = sync.progress(run, episodes=1000)
    # 800 episodes left x 50 steps / 5 steps/s = 8000 s = 133 min
    assert text == ("episode 200 of 1000, 10,000 env steps, 5 steps/s over the last 10 min, about 133 min to go "
                    "(at the last 100 episodes' length)")
    # a finished seed of the same arm whose episodes after 200 were 100 steps long: 800 x 100 / 5 = 267 min
    seed = tmp_path / "other-seed"
    seed.mkdir()
    rows = [lines[0]] + [f"{ep},0,{10_000 + 100 * (ep - 200) if ep > 200 else 50 * ep},1.0,captured,1,1.0,0,0,0"
                         for ep in range(1, 1001)]
    (seed / "metrics.csv").write_text("\n".join(rows) + "\n")
    assert sync.progress(run, episodes=1000, like=[seed]).endswith(
        "about 267 min to go (as its arm's 1 finished seed(s) went on)")
    # under 10 min of clock: no rate yet
    (run / "metrics.csv").write_text("\n".join(lines[:30]) + "\n")
    assert sync.progress(run, episodes=1000) == "episode 29 of 1000, 1,450 env steps"


def test_group_priority_sets_the_scheduling_group_of_a_new_session(tmp_path):
    import subprocess
    import sys

    child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"], start_new_session=True)
    try:
        path = Path(f"/proc/{child.pid}/autogroup")
        if not path.exists():
            assert "no autogroup" in sync.group_priority(child.pid, 5)
            return
        before = path.read_text().split()
        said = sync.group_priority(child.pid, 5)  # raising a nice value needs no privilege
        assert "nice 5" in said
        after = path.read_text().split()
        if not after:  # a sandbox (CI's, once) may read these files back empty: the message is all we can check
            return
        assert after[-1] == "5"
        assert before[0] == after[0]  # the child's own group, not ours
        ours = Path("/proc/self/autogroup").read_text().split()
        if ours:  # CI's sandbox read our own file back empty while the child's was readable
            assert ours[0] != after[0]
    finally:
        child.kill()
        child.wait()


def test_a_sweep_started_fresh_outside_the_checkout_is_seen_and_listed(tmp_path, capsys):
    """`uavsim sweep SWEEP.json --root R` works in R/NAME (NAME the file's own name): status finds that
    process for the live folder R/NAME, and lists the live trials when nothing is committed yet."""
    import subprocess
    import sys

    spec = tmp_path / "extra.json"
    spec.write_text(json.dumps(SPEC))  # name "t"
    live = tmp_path / "root" / "t"
    live.mkdir(parents=True)
    (live / "sweep.json").write_text(json.dumps(SPEC))
    fake = tmp_path / "bin" / "uavsim"  # a process whose command line reads like the sweep's
    fake.parent.mkdir()
    fake.write_text("import time; time.sleep(30)\n")
    child = subprocess.Popen([sys.executable, str(fake), "sweep", str(spec), "--root", str(tmp_path / "root"),
                              "--quiet"])
    try:
        other = tmp_path / "root" / "other"
        other.mkdir()
        for _ in range(100):  # until the child's command line is readable
            if sync.sweep_running(live):
                break
            import time
            time.sleep(0.05)
        assert sync.sweep_running(live) and sync.sweep_running(other) == []
        assert sync.status(tmp_path / "repo" / "t", live) == 0  # nothing committed: no traceback
        out = capsys.readouterr().out
        assert out.splitlines()[1].split() == ["td3-s0", "absent", "absent"]
        assert out.rstrip().endswith("running")
    finally:
        child.kill()
        child.wait()


def test_record_keeps_trials_in_flight_and_retrace_finds_the_first_row_that_differs(tmp_path, one_torch_thread, capsys):
    live, done, partial = _live(tmp_path)
    committed = tmp_path / "repo" / "t"
    assert sync.record(committed, live) == 0
    rec = tmp_path / "repo" / "t-inflight"
    assert sorted(p.name for p in rec.iterdir()) == ["README.md", partial]  # the finished trial is not in flight
    assert sorted(p.name for p in (rec / partial).iterdir()) == ["config.json", "metrics.csv"]
    readme = (rec / "README.md").read_text()
    assert f"`{partial}`: episode 1 of 2" in readme and "retrace" in readme
    capsys.readouterr()
    # the same run, on a slower machine: only the clock differs
    lines = (live / partial / "metrics.csv").read_text().splitlines()
    head = lines[0].split(",")
    t_col, ret = head.index("wall_time"), head.index("return")
    row = lines[1].split(",")
    row[t_col] = str(float(row[t_col]) + 99.0)
    (live / partial / "metrics.csv").write_text("\n".join([lines[0], ",".join(row)]) + "\n")
    assert sync.retrace(rec, live) == 0
    assert "identical over the 1 episodes both have" in capsys.readouterr().out
    # a different return in episode 1: reported with both values
    row[ret] = "123.5"
    (live / partial / "metrics.csv").write_text("\n".join([lines[0], ",".join(row)]) + "\n")
    assert sync.retrace(rec, live) == 1
    out = capsys.readouterr().out
    assert "DIFFERS from episode 1 on (return)" in out and "now return=123.5" in out
    assert sync.record(committed, live, out=tmp_path / "elsewhere") == 0
    assert (tmp_path / "elsewhere" / partial / "metrics.csv").exists()


def test_collect_names_a_trials_checkpoint_relative_to_its_folder(tmp_path):
    # an eval file written by a sweep of older code names the checkpoint by the machine's path
    trial = tmp_path / "live" / "td3-s0"
    trial.mkdir(parents=True)
    data = {"episodes": 2, "meta": {"checkpoint": str(trial / "checkpoint.pt"), "algo": "td3"}}
    (trial / "eval-simple-s12345.json").write_text(json.dumps(data, indent=2) + "\n")
    fixed = json.loads(sync.portable_eval(trial / "eval-simple-s12345.json"))
    assert fixed == {"episodes": 2, "meta": {"checkpoint": "checkpoint.pt", "algo": "td3"}}
    data["meta"]["checkpoint"] = "checkpoint.pt"  # already portable: the bytes as they are
    (trial / "eval-simple-s12345.json").write_text(json.dumps(data))
    assert sync.portable_eval(trial / "eval-simple-s12345.json") == json.dumps(data).encode()
