"""Shipped agents by name: ``uavsim models``, ``uavsim evaluate NAME``,
``uavsim record NAME``, ``uavsim.app.zoo.catalog.load_policy(NAME)``, "did you mean"; and
``agents.load_policy(NAME)`` (``agents.modelpath``: UAVSIM_MODEL_PATH, registered folders, the
``agents.model_dirs`` entry point), without agents importing uavsim."""
from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

import agents
from agents import modelpath
from uavsim.app.zoo import catalog
from uavsim.app.cli import main

pytest.importorskip("torch")

ROOT = Path(__file__).resolve().parents[1]
"""The checkout (the study's trials, pyproject.toml)."""


def test_models_lists_every_shipped_agent_with_its_card(capsys):
    assert main(["models"]) == 0
    out = capsys.readouterr().out
    for name in ("mptd3-simple", "mptd3-norm-simple", "td3-simple", "mptd3-kT30-walls-simple", "mptd3-kT30-walls-guided",
                 "mptd3-kT30-walls-guided-dense", "mptd3-kT30-walls-guided-dense-softobs",
                 "mptd3-kT30-walls-guided-dense-softerobs"):
        line = next(ln for ln in out.splitlines() if ln.startswith(name + ":"))
        assert "capture / tracking rate:" in line and "scenarios/" in line
    walls = next(ln for ln in out.splitlines() if ln.startswith("mptd3-kT30-walls-simple:"))
    assert re.search(r"simple-walls \d+\.\d% / \d+\.\d%", walls) and "recommended for drawn maps" not in walls
    guided = next(ln for ln in out.splitlines() if ln.startswith("mptd3-kT30-walls-guided:"))
    assert re.search(r"complex-walls \d+\.\d% / \d+\.\d%", guided) and "recommended for drawn maps" not in guided
    dense = next(ln for ln in out.splitlines() if ln.startswith("mptd3-kT30-walls-guided-dense:"))
    assert re.search(r"complex-walls \d+\.\d% / \d+\.\d%", dense) and "recommended for drawn maps" not in dense
    soft = next(ln for ln in out.splitlines() if ln.startswith("mptd3-kT30-walls-guided-dense-softobs:"))
    assert re.search(r"complex-walls \d+\.\d% / \d+\.\d%", soft) and "recommended for drawn maps" not in soft
    softer = next(ln for ln in out.splitlines() if ln.startswith("mptd3-kT30-walls-guided-dense-softerobs:"))
    assert re.search(r"complex-walls \d+\.\d% / \d+\.\d%", softer) and "recommended for drawn maps" in softer
    paper = next(ln for ln in out.splitlines() if ln.startswith("mptd3-simple:"))
    assert "the paper's setting" in paper and 'grad_clip_mode="value"' in paper
    norm = next(ln for ln in out.splitlines() if ln.startswith("mptd3-norm-simple:"))
    assert "by total norm at 0.5" in norm and "the paper's setting" not in norm
    assert sum("[" in ln and "recommended for drawn maps" in ln for ln in out.splitlines()) == 1
    assert sum("[" in ln and "the paper's setting" in ln for ln in out.splitlines()) == 1
    assert "The paper's setting: mptd3-simple" in out and "Recommended for drawn maps: mptd3-kT30-walls-guided-dense-softerobs" in out
    assert "The name mptd3-simple is the value-clipping agent" in out and "mptd3-value-simple" in out
    assert not any(ln.startswith("mptd3-value-simple:") for ln in out.splitlines())  # an old name, not an agent


def test_the_listed_rates_are_the_cards_eval_files():
    """Both rates of the default agent, against its trial's eval files (tracking = 1 - collision - exits)."""
    info = catalog.read_card("mptd3-simple")
    trial = ROOT / "runs" / "sweeps" / "study" / "mptd3-value-s0"
    expected = []
    for sc in ("simple", "complex"):
        e = json.loads((trial / f"eval-{sc}-s12345.json").read_text())
        failed = e["outcomes"]["collision"] + e["outcomes"]["out_of_bounds"]
        expected.append((sc, f"{100 * e['outcomes']['captured'] / e['episodes']:.1f}%",
                         f"{100 * (e['episodes'] - failed) / e['episodes']:.1f}%"))
    assert info.rates == expected


def test_the_default_agent_is_the_value_clipping_arms_seed_0():
    """models/mptd3-simple is the actor of runs/sweeps/study/mptd3-value-s0's final checkpoint."""
    trial = ROOT / "runs" / "sweeps" / "study" / "mptd3-value-s0" / "checkpoint.pt"
    shipped, final = agents.load_policy("mptd3-simple"), agents.load_policy(trial)
    np.testing.assert_array_equal(shipped(OBS), final(OBS))
    assert shipped.config["grad_clip_mode"] == "value"
    assert agents.load_policy("mptd3-norm-simple").config["grad_clip_mode"] == "norm"


def test_an_old_name_still_works_with_a_deprecation_message(tmp_path, capsys):
    out = tmp_path / "r.json"
    assert main(["evaluate", "mptd3-value-simple", "--episodes", "1", "--out", str(out), "--sequential"]) == 0
    err = capsys.readouterr().err
    assert "'mptd3-value-simple' is deprecated: use 'mptd3-simple'" in err
    assert json.loads(out.read_text())["meta"]["checkpoint"].endswith("models/mptd3-simple/actor.pt")
    with pytest.warns(FutureWarning, match="'mptd3-value-simple' is deprecated"):
        by_old = agents.load_policy("mptd3-value-simple")  # the library warns as libraries do
    np.testing.assert_array_equal(by_old(OBS), agents.load_policy("mptd3-simple")(OBS))


def test_a_broken_aliases_file_hides_no_model(tmp_path, monkeypatch):
    (tmp_path / modelpath.ALIASES_FILE).write_text("[not an object")
    monkeypatch.setenv(catalog.MODEL_PATH_VAR, str(tmp_path))
    with pytest.warns(UserWarning, match="aliases.json: not a readable"):
        assert modelpath.alias("mptd3-value-simple") == ("mptd3-simple", modelpath.aliases([catalog.SHIPPED_MODELS])
                                                          ["mptd3-value-simple"][1])
    assert catalog.find("td3-simple") is not None


def test_evaluate_by_name(tmp_path, capsys):
    out = tmp_path / "r.json"
    assert main(["evaluate", "mptd3-simple", "--episodes", "2", "--out", str(out), "--sequential"]) == 0
    meta = json.loads(out.read_text())["meta"]
    assert meta["checkpoint"].endswith("models/mptd3-simple/actor.pt")
    assert meta["algo"] == "mptd3"


def test_record_by_name(tmp_path, capsys):
    gif = tmp_path / "w.gif"
    assert main(["record", "mptd3-kT30-walls-simple", "--out", str(gif), "--max-steps", "5", "--size", "120"]) == 0
    assert gif.stat().st_size > 0
    assert "mptd3-kT30-walls-simple" in capsys.readouterr().out


def test_load_policy_by_name():
    policy = catalog.load_policy("mptd3-simple")
    assert policy.algo == "mptd3"


@pytest.mark.parametrize("argv", [["evaluate", "mptd3-simpel", "--episodes", "1"],
                                  ["record", "mptd3-simpel", "--out", "x.gif"]])
def test_unknown_name_says_did_you_mean_and_lists(argv, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "did you mean 'mptd3-simple'?" in err
    assert "td3-simple" in err and "uavsim models" in err


def test_a_path_keeps_its_own_message(tmp_path, capsys):
    assert main(["evaluate", str(tmp_path / "nope.pt"), "--episodes", "1"]) == 2
    assert "did you mean" not in capsys.readouterr().err


def test_model_path_variable_adds_folders(tmp_path, monkeypatch, capsys):
    mine = tmp_path / "zoo" / "my-agent"
    mine.mkdir(parents=True)
    shutil.copy(catalog.SHIPPED_MODELS / "td3-simple" / "actor.pt", mine / "actor.pt")
    monkeypatch.setenv(catalog.MODEL_PATH_VAR, str(tmp_path / "zoo"))
    assert catalog.find("my-agent") == mine / "actor.pt"
    assert main(["models"]) == 0
    assert "my-agent: map not stated" in capsys.readouterr().out


# ---------------------------------------------------------------------------- agents.load_policy by name
OBS = np.random.default_rng(0).uniform(-1, 1, (16, 20)).astype(np.float32)


def _clean_env(**more) -> dict:
    env = {k: v for k, v in os.environ.items() if k != modelpath.MODEL_PATH_VAR}
    return {**env, **more}


def test_agents_load_policy_takes_a_name():
    by_name = agents.load_policy("mptd3-simple")
    by_file = agents.load_policy(catalog.SHIPPED_MODELS / "mptd3-simple" / "actor.pt")
    np.testing.assert_array_equal(by_name(OBS), by_file(OBS))
    assert catalog.SHIPPED_MODELS in modelpath.model_dirs()  # registered when uavsim.app.zoo.catalog was imported


def test_the_model_path_comes_first(tmp_path, monkeypatch):
    shadow = tmp_path / "mptd3-simple"
    shadow.mkdir()
    shutil.copy(catalog.SHIPPED_MODELS / "td3-simple" / "actor.pt", shadow / "actor.pt")
    monkeypatch.setenv(catalog.MODEL_PATH_VAR, os.pathsep.join([str(tmp_path / "missing"), str(tmp_path)]))
    assert agents.load_policy("mptd3-simple").algo == "td3"
    assert modelpath.model_dirs()[:3] == [tmp_path / "missing", tmp_path, catalog.SHIPPED_MODELS]


def test_a_file_of_that_name_is_a_file(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "mptd3-simple").write_bytes(b"not a checkpoint")
    with pytest.raises(agents.CheckpointError, match="mptd3-simple: not a readable checkpoint"):
        agents.load_policy("mptd3-simple")


def test_an_unknown_name_lists_the_names_and_the_folders(tmp_path, monkeypatch):
    monkeypatch.setenv(catalog.MODEL_PATH_VAR, str(tmp_path))
    with pytest.raises(agents.UnknownModelError) as info:
        agents.load_policy("mptd3-simpel")
    message = str(info.value)
    assert message.startswith("mptd3-simpel: no such file, and no model of that name; did you mean 'mptd3-simple'?")
    assert "td3-simple" in message and "mptd3-kT30-walls-simple" in message
    assert f"looked in: {tmp_path}, {catalog.SHIPPED_MODELS}" in message
    assert info.value.names == catalog.model_names() and tmp_path in info.value.dirs


def test_agents_alone_finds_names_on_the_model_path_without_importing_uavsim(tmp_path):
    zoo = tmp_path / "zoo" / "my-agent"
    zoo.mkdir(parents=True)
    shutil.copy(catalog.SHIPPED_MODELS / "td3-simple" / "actor.pt", zoo / "actor.pt")
    code = ("import sys, agents\np = agents.load_policy('my-agent')\n"
            "print(p.algo, sorted(m for m in sys.modules if m.split('.')[0] == 'uavsim'))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, cwd=tmp_path,
                         env=_clean_env(**{modelpath.MODEL_PATH_VAR: str(tmp_path / "zoo")}))
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["td3", "[]"]


def test_an_entry_point_adds_the_shipped_models_in_a_fresh_interpreter(tmp_path):
    """What ``pip install`` makes of pyproject's ``agents.model_dirs`` entry point, as a dist-info
    folder on the path: ``import agents; agents.load_policy("mptd3-simple")`` with nothing else."""
    info = tmp_path / "site" / "uavsim_models_probe-0.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: uavsim-models-probe\nVersion: 0\n")
    (info / "entry_points.txt").write_text(f"[{modelpath.ENTRY_POINT_GROUP}]\n"
                                           "uavsim = uavsim.app.zoo.catalog:shipped_model_dirs\n"
                                           "broken = no_such_module_xyz:dirs\n")
    code = ("import sys, warnings, agents\nwarnings.simplefilter('always')\n"
            "a = agents.load_policy('mptd3-simple'); b = agents.load_policy(sys.argv[1])\n"
            "import numpy as np\nx = np.ones((3, 20), np.float32)\n"
            "print(a.algo, bool((a(x) == b(x)).all()))\n")
    path = str(catalog.SHIPPED_MODELS / "mptd3-simple" / "actor.pt")
    env = _clean_env(PYTHONPATH=os.pathsep.join([str(tmp_path / "site"), str(ROOT)]))
    out = subprocess.run([sys.executable, "-c", code, path], capture_output=True, text=True, timeout=120,
                         cwd=tmp_path, env=env)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["mptd3", "True"]
    assert "entry point 'broken' (no_such_module_xyz:dirs) failed" in out.stderr  # warned, did not hide the rest


def test_pyproject_declares_the_model_dirs_entry_point():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    declared = project.get("entry-points", {}).get(modelpath.ENTRY_POINT_GROUP, {})
    assert declared == {"uavsim": "uavsim.app.zoo.catalog:shipped_model_dirs"}, (
        "pyproject.toml needs [project.entry-points.\"agents.model_dirs\"] uavsim = "
        "\"uavsim.app.zoo.catalog:shipped_model_dirs\" (then pip install -e . again)")
