"""``uavsim demo``, the README's main job, end to end on a tiny budget."""
import json

import pytest

from uavsim.app.cli import main

pytestmark = pytest.mark.usefixtures("one_torch_thread")

TINY = ["--set", "hidden_sizes=[32,32]", "--set", "batch_size=32", "--set", "learning_starts=50",
        "--no-progress", "--no-tensorboard", "--threads", "1"]


def test_demo_evaluates_and_records(tmp_path, capsys):
    run = tmp_path / "run"
    assert main(["train", "--algo", "mptd3", "--episodes", "1", "--max-steps", "80", "--out", str(run), *TINY]) == 0
    out = tmp_path / "demo" / "flight.gif"
    model = str(run / "checkpoint.pt")
    assert main(["demo", "--model", model, "--episodes", "3", "--out", str(out)]) == 0
    result = json.loads((tmp_path / "demo" / "flight-evaluation.json").read_text())
    assert result["episodes"] == 3 and result["meta"]["scenario"] == "complex"
    assert out.exists() and sorted(p.name for p in out.parent.glob("flight_ep*.png")) == [
        "flight_ep1.png", "flight_ep2.png", "flight_ep3.png"]
    printed = capsys.readouterr().out
    failed = result["outcomes"]["collision"] + result["outcomes"]["out_of_bounds"]
    summary = (f"{model} on complex, 3 episodes: capture rate {100 * result['outcomes']['captured'] / 3:.1f} %  "
               f"tracking rate {100 * (3 - failed) / 3:.1f} %")
    assert summary in printed  # the agent, the map and both rates
    assert str(out) in printed


def test_demo_flies_the_default_agent_by_name():
    from uavsim.app.cli import build_parser
    from uavsim.app.zoo import catalog

    default = build_parser().parse_args(["demo"]).model
    assert default == catalog.PAPERS == "mptd3-simple"
    policy = catalog.load_policy(default)
    assert policy.config["grad_clip_mode"] == "value"  # the default config's clipping, not the norm-clipped agent


def test_demo_without_a_model_says_how_to_get_one(tmp_path, capsys):
    assert main(["demo", "--model", str(tmp_path / "missing.pt")]) == 2
    err = capsys.readouterr().err
    assert "no such file" in err and "uavsim train" in err
    assert main(["demo", "--model", "mptd3-simpel"]) == 2
    assert "did you mean 'mptd3-simple'" in capsys.readouterr().err
