"""``uavsim record`` (and ``watch``, the editor's fly key) flies the policy ``uavsim evaluate``
flies, so recording seed S shows the episode the evaluation counted for seed S."""
from __future__ import annotations

import json
import re

import numpy as np
import pytest

pytest.importorskip("torch")
pytest.importorskip("imageio")

from uavsim.app.cli import main  # noqa: E402


def test_flight_flies_the_numpy_actor_of_evaluate():
    from agents.numpy_policy import NumpyPolicy
    from uavsim.app.evaluation.results import numpy_actor
    from uavsim.app.zoo.catalog import load_policy
    from uavsim.app.recording.video import flight

    env, act, name, choice = flight("mptd3-simple", "complex", {}, render_mode="rgb_array", size=100, seed=0)
    env.close()
    assert isinstance(act, NumpyPolicy)
    reference = numpy_actor(load_policy("mptd3-simple"))
    obs = np.random.default_rng(0).uniform(-1, 1, (16, 20)).astype(np.float32)
    for row in obs:
        np.testing.assert_array_equal(act(row), reference(row))


@pytest.mark.parametrize("seed", [12345, 12347])
def test_a_recorded_seed_is_the_evaluated_episode(tmp_path, capsys, seed):
    out = tmp_path / "e.json"
    assert main(["evaluate", "mptd3-simple", "--scenario", "complex", "--episodes", "1", "--seed", str(seed),
                 "--out", str(out), "--no-progress"]) == 0
    evaluated = json.loads(out.read_text())
    capsys.readouterr()
    assert main(["record", "mptd3-simple", "--scenario", "complex", "--seed", str(seed), "--size", "100",
                 "--out", str(tmp_path / "r.gif")]) == 0
    m = re.search(r"episode 1: (\w+) after (\d+) steps, return (-?[\d.]+)", capsys.readouterr().out)
    assert m, "record printed no episode line"
    outcome, steps, ret = m.group(1), int(m.group(2)), float(m.group(3))
    assert evaluated["outcomes"][outcome] == 1
    assert steps == evaluated["mean_steps"]
    assert ret == pytest.approx(evaluated["mean_return"], abs=0.006)  # printed to 2 decimals


def test_record_applies_the_training_settings_evaluate_applies(tmp_path, capsys):
    """The walls agent on a map whose lidar is blind to the walls: both commands fly it with the
    walls it trained with (and say so), so the recorded episode is the evaluated one."""
    out = tmp_path / "e.json"
    assert main(["evaluate", "mptd3-kT30-walls-simple", "--scenario", "complex", "--episodes", "1", "--seed", "12345",
                 "--out", str(out), "--no-progress"]) == 0
    evaluated = json.loads(out.read_text())
    assert "detect_walls=true" in capsys.readouterr().err
    assert main(["record", "mptd3-kT30-walls-simple", "--scenario", "complex", "--seed", "12345", "--size", "100",
                 "--out", str(tmp_path / "r.gif")]) == 0
    captured = capsys.readouterr()
    assert "detect_walls=true" in captured.err
    m = re.search(r"episode 1: (\w+) after (\d+) steps", captured.out)
    assert m and evaluated["outcomes"][m.group(1)] == 1 and int(m.group(2)) == evaluated["mean_steps"]
