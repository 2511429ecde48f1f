"""tools/sweep_sync.py: a sweep's live folder outside the checkout; only finished trials' result
files (never replay pools or TensorBoard) are collected into the committed folder."""
import importlib.util
import json
from pathlib import Path

from uavsim.app import sweep as sw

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
    s = sw.load_sweep(live / "sweep.json")
    done, partial = s.trials
    sw.run_trial(done, live / done.name, episodes=2, checkpoint_every=1, evaluate=s.evaluate,
                 tensorboard=True, threads=None)
    sw.run_trial(partial, live / partial.name, episodes=1, checkpoint_every=1, evaluate=None,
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
