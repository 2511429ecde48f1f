"""``uavsim record``, ``uavsim plot`` and ``uavsim scenario preview`` end to end, tiny budgets."""
from __future__ import annotations

import importlib.util
import json
import re

import numpy as np
import pytest

from uavsim.app.cli import main
from uavsim.params import ArenaParams, Obstacle, PursuerParams, PursuerSpawn, Scenario
from agents.metrics import METRICS_HEADER, MetricsError, read_metrics, trailing_mean
from uavsim.app.plots.curves import plot_curves, preview_scenario

import imageio.v3 as iio

requires_env = pytest.mark.skipif(importlib.util.find_spec("uavsim.env") is None,
                                  reason="record needs the env (uavsim.env not written yet)")


def frame_hw(scenario, size: int) -> tuple[int, int]:
    """(rows, columns) of a recorded frame: the arena, ``size`` wide, plus the HUD side panel."""
    from uavsim.render import Renderer
    from uavsim.scenario import load_scenario

    return Renderer(load_scenario(scenario), size=size).frame_shape[:2]


def episode_steps(stdout: str) -> list[int]:
    return [int(n) for n in re.findall(r"episode \d+: \w+ after (\d+) steps", stdout)]


@pytest.fixture
def wide_map(tmp_path):
    """A 300 x 200 arena: 600 x 400 at --size 600, 301 x 201 at --size 301 (plus the panel)."""
    path = tmp_path / "wide.json"
    path.write_text(json.dumps({
        "name": "wide",
        "arena": {"width": 300, "height": 200},
        "obstacles": [{"x": 150, "y": 100, "radius": 15}, {"x": 60, "y": 150, "radius": 10}],
    }))
    return path


@requires_env
def test_record_gif_frame_count_and_pngs(tmp_path, wide_map, capsys):
    out = tmp_path / "flight.gif"
    rc = main(["record", "--policy", "random", "--scenario", str(wide_map), "--out", str(out),
               "--episodes", "2", "--max-steps", "6", "--fps", "10", "--hold", "0.5", "--seed", "3"])
    assert rc == 0
    stdout = capsys.readouterr().out
    steps = episode_steps(stdout)
    assert len(steps) == 2 and all(1 <= s <= 6 for s in steps)
    assert str(out) in stdout
    frames = iio.imread(out, index=None)
    # per episode: the reset frame and one per step; the final one is held by its duration
    assert frames.shape == (sum(s + 1 for s in steps), *frame_hw(wide_map, 600), 3)
    assert frame_hw(wide_map, 600)[0] == 400 and frame_hw(wide_map, 600)[1] > 600
    meta = iio.immeta(out, index=None)
    assert meta["loop"] == 0
    durations = [iio.immeta(out, index=i)["duration"] for i in range(frames.shape[0])]
    assert durations[0] == 100  # ms at 10 fps
    assert durations[steps[0]] == 100 * (1 + 5)  # end of episode 1, held 0.5 s
    assert durations[-1] == 600
    for ep in (1, 2):
        png = iio.imread(tmp_path / f"flight_ep{ep}.png")
        assert png.shape == (*frame_hw(wide_map, 600), 3)
    # the GIF's palette is quantised, so the last GIF frame is only close to the lossless PNG
    assert np.abs(png.astype(int) - frames[-1].astype(int)).mean() < 3


@requires_env
@pytest.mark.parametrize("size", [600, 301])
def test_record_mp4_dimensions_are_not_resized(tmp_path, wide_map, capsys, size):
    h, w = frame_hw(wide_map, size)
    shape = (h + h % 2, w + w % 2)
    out = tmp_path / "flight.mp4"
    rc = main(["record", "--policy", "pursuit", "--scenario", str(wide_map), "--out", str(out),
               "--max-steps", "5", "--size", str(size), "--fps", "10", "--hold", "0.3"])
    assert rc == 0
    steps = episode_steps(capsys.readouterr().out)
    video = iio.imread(out, index=None)
    # 301 x 201 frames are padded by one edge row/column to even dims (yuv420p), never scaled
    assert video.shape == (steps[0] + 1 + 3, *shape, 3)
    png = iio.imread(tmp_path / "flight.png")
    assert png.shape == (h, w, 3) and h == round(size * 200 / 300)
    # the picture is where it was drawn: the obstacle at (150, 100) is green in the video too
    row, col = int(h - 100 * h / 200), int(150 * size / 300)
    r, g, b = video[-1][row, col].astype(int)
    assert g > r + 30 and g > b + 30


@requires_env
def test_record_complex_with_scripted_pursuit(tmp_path, capsys):
    out = tmp_path / "complex.gif"
    assert main(["record", "--policy", "pursuit", "--scenario", "complex", "--out", str(out),
                 "--size", "200", "--max-steps", "40", "--seed", "3"]) == 0
    stdout = capsys.readouterr().out
    assert re.search(r"episode 1: (captured|collision|out_of_bounds|timeout) after \d+ steps", stdout)
    assert (tmp_path / "complex.png").is_file()


@requires_env
def test_record_a_training_checkpoint(tmp_path, capsys):
    agents = pytest.importorskip("agents")
    if not hasattr(agents, "load_policy") or importlib.util.find_spec("uavsim.app.commands.train") is None:
        pytest.skip("agents.load_policy / uavsim train not written yet")
    run = tmp_path / "run"
    assert main(["train", "--algo", "td3", "--episodes", "1", "--max-steps", "40", "--out", str(run),
                 "--no-progress", "--no-tensorboard", "--threads", "1"]) == 0
    capsys.readouterr()
    out = tmp_path / "trained.gif"
    assert main(["record", str(run / "checkpoint.pt"), "--out", str(out), "--max-steps", "4",
                 "--size", "200"]) == 0
    steps = episode_steps(capsys.readouterr().out)
    assert iio.imread(out, index=None).shape == (steps[0] + 1, *frame_hw("simple", 200), 3)
    assert main(["record", str(tmp_path / "missing.pt"), "--out", str(out)]) == 2
    assert "missing.pt" in capsys.readouterr().err


def test_record_argument_errors(tmp_path, capsys):
    assert main(["record", "--out", str(tmp_path / "x.gif")]) == 2
    assert "CHECKPOINT or --policy" in capsys.readouterr().err
    assert main(["record", "--policy", "random", "--out", str(tmp_path / "x.avi")]) == 2
    assert ".gif or .mp4" in capsys.readouterr().err


def test_pursuit_policy_turns_toward_the_evader():
    from uavsim.policies import pursuit_policy

    act = pursuit_policy(Scenario())
    obs = np.zeros(20, np.float32)
    obs[8:17] = 1.0  # nothing in sight
    obs[19] = 0.5  # evader 90 deg to the left
    assert act(obs)[0] == 1.0 and act(obs)[1] == 1.0
    obs[19] = -0.05  # 9 deg to the right: less than one step's full turn
    assert -1.0 < act(obs)[0] < 0
    obs[19] = 0.0
    obs[8 + 4] = 0.2  # something 3 units straight ahead: turn away and brake
    a = act(obs)
    assert a[1] == -1.0


# ---------------------------------------------------------------------------- plot
def write_run(run_dir, algo, n=120, seed=0, header=METRICS_HEADER, config=True):
    rng = np.random.default_rng(seed)
    run_dir.mkdir(parents=True)
    if config:
        (run_dir / "config.json").write_text(json.dumps({"algo": algo, "scenario": "simple"}))
    success = rng.random(n) < np.linspace(0.05, 0.95, n)
    lines = [",".join(header)]
    total = 0
    for i in range(n):
        steps = int(rng.integers(20, 500))
        total += steps
        rate = success[max(0, i - 99):i + 1].mean()
        loss = "" if i < 2 else f"{rng.random():.4f}"
        lines.append(f"{i + 1},{steps},{total},{rng.normal(10 * success[i], 3):.3f},"
                     f"{'captured' if success[i] else 'collision'},{int(success[i])},{rate:.4f},{loss},{loss},{i * 0.7:.2f}")
    (run_dir / "metrics.csv").write_text("\n".join(lines) + "\n")
    return run_dir


def test_plot_two_runs(tmp_path, capsys):
    td3 = write_run(tmp_path / "td3", "td3")
    mptd3 = write_run(tmp_path / "mptd3", "mptd3", seed=1)
    out = tmp_path / "curves.png"
    assert main(["plot", str(td3), str(mptd3), "--out", str(out), "--window", "10"]) == 0
    assert str(out) in capsys.readouterr().out
    img = iio.imread(out)
    assert img.ndim == 3 and img.shape[1] > 2 * img.shape[0]  # three panels side by side


def test_plot_adds_the_evaluations_of_a_run_that_has_them(tmp_path, capsys):
    from agents.evalcb import EVAL_HEADER
    from uavsim.app.plots.curves import eval_series

    run = write_run(tmp_path / "mptd3", "mptd3")
    assert eval_series(run) is None
    plain = tmp_path / "plain.png"
    assert main(["plot", str(run), "--out", str(plain)]) == 0
    rows = ["10,900,20,0.25,1.5,0.5,300.0,1", "20,1900,20,0.8,9.0,2.0,150.0,1", "bad,row"]
    old = [h for h in EVAL_HEADER if h != "tracking_rate"]  # a file written before that column existed
    (run / "evaluations.csv").write_text(",".join(old) + "\n" + "\n".join(rows) + "\n")
    episodes, success, k, _ = eval_series(run)
    assert episodes.tolist() == [10, 20] and success.tolist() == [25.0, 80.0] and k == 20
    with_evals = tmp_path / "evals.png"
    assert main(["plot", str(run), "--out", str(with_evals)]) == 0
    a, b = iio.imread(plain), iio.imread(with_evals)
    assert a.shape == b.shape and (a != b).any(axis=2).sum() > 200  # a dashed curve and a legend were drawn


def test_plot_errors(tmp_path, capsys):
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main(["plot", str(empty), "--out", str(tmp_path / "c.png")]) == 2
    assert "no metrics.csv" in capsys.readouterr().err
    bad = write_run(tmp_path / "bad", "td3", header=("episode", "steps", "reward"))
    assert main(["plot", str(bad), "--out", str(tmp_path / "c.png")]) == 2
    assert "header must be exactly episode,steps,total_steps" in capsys.readouterr().err
    with pytest.raises(MetricsError, match="not a directory"):
        read_metrics(tmp_path / "nowhere")


def test_metrics_parsing_and_smoothing(tmp_path):
    run = write_run(tmp_path / "r", "mptd3", n=30, config=False)
    m = read_metrics(run)
    assert m["episode"].tolist() == list(range(1, 31))
    assert np.isnan(m["critic_loss"][0]) and not np.isnan(m["critic_loss"][5])
    assert set(m["outcome"]) <= {"captured", "collision"}
    assert np.allclose(trailing_mean(np.array([1.0, 3.0, 5.0, 7.0]), 2), [1.0, 2.0, 4.0, 6.0])
    assert np.allclose(trailing_mean(np.array([np.nan, 2.0, 4.0]), 3), [np.nan, 2.0, 3.0], equal_nan=True)
    plot_curves([run], tmp_path / "one.png", window=5)  # a label from the dir name works too
    assert (tmp_path / "one.png").is_file()


# ---------------------------------------------------------------------------- scenario preview
def test_preview_fixed_map(tmp_path, capsys):
    pytest.importorskip("uavsim.scenario")
    out = tmp_path / "map.png"
    assert main(["scenario", "preview", "simple", "--out", str(out), "--size", "700"]) == 0
    assert "simple: 7 obstacles" in capsys.readouterr().out
    assert iio.imread(out).shape[1] == 700


def test_preview_per_episode_generator(tmp_path, capsys):
    pytest.importorskip("uavsim.scenario")
    src = tmp_path / "gen.json"
    src.write_text(json.dumps({
        "name": "gen",
        "obstacle_generator": {"count": 12, "radius_min": 4, "radius_max": 10, "per_episode": True},
    }))
    out = tmp_path / "gen.png"
    assert main(["scenario", "preview", str(src), "--out", str(out)]) == 0
    stdout = capsys.readouterr().out
    assert "gen: 12 obstacles" in stdout and "one sample layout" in stdout
    assert out.is_file()


def test_preview_bad_file_is_an_error(tmp_path, capsys):
    pytest.importorskip("uavsim.scenario")
    src = tmp_path / "bad.json"
    src.write_text('{"arena": {"width": -3}}')
    assert main(["scenario", "preview", str(src), "--out", str(tmp_path / "m.png")]) == 2
    assert "bad.json" in capsys.readouterr().err


def test_preview_draws_obstacles_where_they_are(tmp_path):
    sc = Scenario(name="hand", arena=ArenaParams(300, 200), obstacles=(Obstacle(100, 50, 20),),
                  pursuer=PursuerParams(spawn=PursuerSpawn(250, 150, 0.0)))
    out = preview_scenario(sc, tmp_path / "hand.png", size=800)
    img = iio.imread(out)
    assert img.shape[1] == 800
    # somewhere in the picture there is the obstacle green and the pursuer-spawn blue
    f = img[..., :3].astype(int)
    assert ((f[..., 1] > f[..., 0] + 40) & (f[..., 1] > f[..., 2] + 40)).sum() > 500
    assert ((f[..., 2] > 150) & (f[..., 0] < 80)).sum() > 10
