"""uavsim sweep --ship: a finished trial becomes a named agent (actor.pt + model card); the card's
command trains the same run outside the sweep; nothing shipped is overwritten."""
import csv
import json
import shlex

import numpy as np
import pytest

from uavsim.app.sweep.model import SweepError
from uavsim.app.sweep.spec import load_sweep
from uavsim.app.sweep.trials import run_trial
from uavsim.app.sweep.ship import model_card, ship, train_command

SPEC = {"name": "t", "episodes": 3, "checkpoint_every": 1, "tensorboard": False,
        "base": {"scenario": "simple", "noise": False, "env": {"max_steps": 40},
                 "agent": {"learning_starts": 20, "batch_size": 8, "hidden_sizes": [16, 16]}},
        "arms": [{"name": "plain", "algo": "td3"},
                 {"name": "clipped", "algo": "mptd3", "agent": {"grad_clip_mode": "value", "timeout_mode": "fail"}}],
        "grid": {"seed": [0, 1]},
        "evaluate": {"scenarios": ["simple", "complex"], "episodes": 4}}


@pytest.fixture
def study(tmp_path, one_torch_thread):
    """A sweep folder whose trials are all finished but ``clipped-s1``, which trained 1 episode."""
    folder = tmp_path / "t"
    folder.mkdir()
    (folder / "sweep.json").write_text(json.dumps(SPEC))
    s = load_sweep(folder / "sweep.json")
    for t in s.trials:
        partial = t.name == "clipped-s1"
        run_trial(t, folder / t.name, episodes=1 if partial else s.episodes, checkpoint_every=1,
                  evaluate=None if partial else s.evaluate, tensorboard=False, threads=None)
    return folder, s


def _rows(path):
    with open(path) as f:
        return [{k: v for k, v in r.items() if k != "wall_time"} for r in csv.DictReader(f)]


def test_the_cards_command_trains_the_same_run_outside_the_sweep(study, tmp_path):
    from uavsim.app.cli import main

    folder, s = study
    trial = next(t for t in s.trials if t.name == "clipped-s0")
    command = train_command(trial, s.episodes)
    assert command == ("uavsim train --algo mptd3 --scenario simple --no-noise --seed 0 --episodes 3 --threads 1 "
                       "--set batch_size=8 --set grad_clip_mode=value --set 'hidden_sizes=[16, 16]' "
                       "--set learning_starts=20 --set timeout_mode=fail --env-kwargs max_steps=40")
    out = tmp_path / "outside"
    argv = shlex.split(command)[1:] + ["--out", str(out), "--no-progress", "--no-tensorboard"]
    assert main(argv) == 0
    ours, theirs = _rows(out / "metrics.csv"), _rows(folder / trial.name / "metrics.csv")
    assert len(ours) == 3 and ours == theirs  # returns, losses and outcomes to the last digit


def test_ship_writes_the_final_actor_and_a_card_with_the_arm_across_seeds(study, tmp_path):
    import agents

    folder, s = study
    out = ship(folder / "plain-s1", tmp_path / "models" / "td3-x", reps=200)
    policy, final = agents.load_policy(out / "actor.pt"), agents.load_policy(folder / "plain-s1" / "checkpoint.pt")
    obs = np.random.default_rng(0).uniform(-1, 1, size=(16, 20)).astype(np.float32)
    assert np.array_equal(np.stack([policy(o) for o in obs]), np.stack([final(o) for o in obs]))
    card = (out / "MODEL_CARD.md").read_text()
    assert card.startswith("# TD3 pursuer, trained on the simple map — study arm plain: batch_size=8 hidden_sizes=[16, 16]")
    assert "--seed 1 --episodes 3" in card and "seeds finished" in card
    # its own tests, in the sweep's order, each row from its eval file
    for scenario in ("simple", "complex"):
        e = json.loads((folder / "plain-s1" / f"eval-{scenario}-s12345.json").read_text())
        tracking = 1 - (e["outcomes"]["collision"] + e["outcomes"]["out_of_bounds"]) / e["episodes"]
        assert f"| {scenario} | 4 | {100 * e['success_rate']:.1f} % | {100 * tracking:.1f} % |" in card
    assert card.index("| simple | 4 |") < card.index("| complex | 4 |")
    # the arm over its two finished seeds: rliable's IQM of two values is their mean
    rates = [json.loads((folder / f"plain-s{k}" / "eval-simple-s12345.json").read_text())["success_rate"]
             for k in (0, 1)]
    assert f"| simple | 2 | {100 * sum(rates) / 2:.1f} % [" in card
    # and the arm's tracking rate beside it, with this seed's own
    tracks = [1 - (e["outcomes"]["collision"] + e["outcomes"]["out_of_bounds"]) / e["episodes"]
              for e in (json.loads((folder / f"plain-s{k}" / "eval-simple-s12345.json").read_text()) for k in (0, 1))]
    row = next(ln for ln in card.splitlines() if ln.startswith("| simple | 2 |"))
    assert f"| {100 * rates[1]:.1f} % | {100 * sum(tracks) / 2:.1f} % [" in row and row.count("%") >= 4
    assert "(`plain`: 2 of 2 seeds finished)" in card


def test_uavsim_models_reads_a_shipped_trials_card(study, tmp_path, monkeypatch):
    from uavsim.app.zoo import catalog

    folder, _ = study
    ship(folder / "clipped-s0", tmp_path / "m" / "mptd3-x", reps=200)
    monkeypatch.setenv(catalog.MODEL_PATH_VAR, str(tmp_path / "m"))
    info = catalog.read_card("mptd3-x")
    e = {sc: json.loads((folder / "clipped-s0" / f"eval-{sc}-s12345.json").read_text()) for sc in ("simple", "complex")}
    tracking = {sc: 1 - (e[sc]["outcomes"]["collision"] + e[sc]["outcomes"]["out_of_bounds"]) / e[sc]["episodes"]
                for sc in e}
    assert info.rates == [(sc, f"{100 * e[sc]['success_rate']:.1f}%", f"{100 * tracking[sc]:.1f}%")
                          for sc in ("simple", "complex")]
    assert info.scenario.startswith("scenarios/simple.json")
    assert 'grad_clip_mode="value"' in info.title and 'timeout_mode="fail"' in info.title
    # only the evaluation table gives rates, not a table above it whose third column has one too
    card = tmp_path / "m" / "mptd3-x" / "MODEL_CARD.md"
    text = card.read_text().replace("## Evaluation", "| simple | 3 | 95.0 % | 96.0 % | > 99 % |\n\n## Evaluation")
    card.write_text(text)
    assert catalog.read_card("mptd3-x").rates == info.rates


def test_ship_refuses_an_unfinished_trial_a_stranger_folder_and_an_existing_agent(study, tmp_path):
    folder, _ = study
    with pytest.raises(SweepError, match="clipped-s1.*is not finished"):
        ship(folder / "clipped-s1", tmp_path / "a")
    assert not (tmp_path / "a").exists()
    with pytest.raises(SweepError, match="has no trial 'nope'.*plain-s0"):
        model_card(folder / "nope")
    with pytest.raises(SweepError, match="not a trial folder of a sweep"):
        model_card(tmp_path)
    dest = tmp_path / "models" / "mptd3-simple"
    dest.mkdir(parents=True)
    (dest / "actor.pt").write_bytes(b"the shipped agent")
    with pytest.raises(SweepError, match="already holds actor.pt; move that agent"):
        ship(folder / "clipped-s0", dest, reps=200)
    assert (dest / "actor.pt").read_bytes() == b"the shipped agent" and not (dest / "MODEL_CARD.md").exists()


def test_the_command_line_needs_out(study, capsys):
    from uavsim.app.cli import main

    folder, _ = study
    assert main(["sweep", "--ship", str(folder / "plain-s0")]) == 2
    assert "--ship: needs --out DIR" in capsys.readouterr().err


def test_the_card_names_the_agent_and_its_old_names(study, tmp_path):
    folder, _ = study
    models_dir = tmp_path / "zoo"
    models_dir.mkdir()
    (models_dir / "aliases.json").write_text(json.dumps({"old-x": {"now": "mptd3-x", "why": "renamed for a test"}}))
    card = (ship(folder / "clipped-s0", models_dir / "mptd3-x", reps=200) / "MODEL_CARD.md").read_text()
    assert "Shipped as `mptd3-x`" in card
    assert "The old name `old-x` still works, deprecated (renamed for a test)." in card
    # both rates' verdict needs 3 seeds; with 1 finished seed of its arm the card says so
    assert "fewer than 3 seeds" in card
