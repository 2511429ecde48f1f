"""The installed package runs its main job: a wheel built from this checkout, installed without
``-e`` into a fresh venv and run from a folder that is not the checkout, lists the shipped agents,
runs ``uavsim demo``, loads ``agents.load_policy("mptd3-simple")``, flies an agent with the map it
trained on and fine-tunes a shipped agent (the models and maps are package data).

No network: the wheel is built with the venv's own setuptools (``--no-build-isolation``) and
installed with ``--no-deps``; the fresh venv sees this venv's dependencies through a ``.pth`` file
naming its site-packages folder. A plain path line in a ``.pth`` file does not run the ``.pth``
files inside that folder, so the checkout's editable install stays out of sight (checked below)."""
from __future__ import annotations

import subprocess
import sys
import sysconfig
import tomllib
import venv
import zipfile
from pathlib import Path

import pytest

from conftest import HEADLESS

pytest.importorskip("torch")
pytest.importorskip("pygame")

ROOT = Path(__file__).resolve().parents[1]
ENV = {**{k: v for k, v in HEADLESS.items() if k not in ("PYTHONPATH", "PYTHONHOME", "UAVSIM_MODEL_PATH")},
       "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
"""No display, nothing of the checkout on the path, one thread (the test box is shared)."""


def _sources(dest: Path) -> None:
    """Copy what the wheel is built from: pyproject.toml, the readme and the top folder of every
    package it lists (so the build leaves no build/ folder in the checkout and packs no stale file)."""
    import shutil

    pyproject = tomllib.loads((ROOT / "pyproject.toml").read_text())
    setuptools = pyproject["tool"]["setuptools"]
    mapped = setuptools.get("package-dir", {})
    tops = {Path(mapped.get(p, p.replace(".", "/"))).parts[0] for p in setuptools["packages"]}
    for name in ["pyproject.toml", pyproject["project"]["readme"]]:
        shutil.copy2(ROOT / name, dest / name)
    for top in sorted(tops):
        shutil.copytree(ROOT / top, dest / top, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """(the fresh venv's bin folder, a working folder outside the checkout, the wheel)."""
    base = tmp_path_factory.mktemp("wheel")
    src, dist, env_dir, work = base / "src", base / "dist", base / "venv", base / "work"
    for d in (src, dist, work):
        d.mkdir()
    _sources(src)
    pip = [sys.executable, "-m", "pip", "--disable-pip-version-check", "--no-input"]
    built = subprocess.run([*pip, "wheel", "-q", "--no-deps", "--no-build-isolation", "-w", str(dist), "."],
                           cwd=src, capture_output=True, text=True, timeout=300, env=ENV)
    assert built.returncode == 0, built.stdout + built.stderr
    (wheel,) = dist.glob("uavsim-*.whl")
    venv.create(env_dir, with_pip=False)
    python = env_dir / "bin" / "python"
    done = subprocess.run([*pip, "--python", str(python), "install", "-q", "--no-deps", str(wheel)],
                          capture_output=True, text=True, timeout=300, env=ENV)
    assert done.returncode == 0, done.stdout + done.stderr
    site = subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                          capture_output=True, text=True, check=True).stdout.strip()
    deps = {sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]}
    (Path(site) / "uavsim-test-deps.pth").write_text("".join(f"{d}\n" for d in sorted(deps)))
    return env_dir / "bin", work, wheel


def _run(installed, *args: str, timeout: int = 120) -> subprocess.CompletedProcess:
    bin_dir, work, _ = installed
    out = subprocess.run([str(bin_dir / args[0]), *args[1:]], cwd=work, capture_output=True, text=True,
                         timeout=timeout, env=ENV)
    assert out.returncode == 0, out.stdout + out.stderr
    return out


def test_the_wheel_ships_every_file_of_every_model_folder(installed):
    names = set(zipfile.ZipFile(installed[2]).namelist())
    for model in (ROOT / "models").iterdir():
        if model.is_dir() and (model / "actor.pt").is_file():
            for f in model.iterdir():
                assert f"uavsim/models/{model.name}/{f.name}" in names  # networks.pt too: --init-from
    assert "uavsim/models/aliases.json" in names and "uavsim/scenarios/simple.json" in names
    assert not [n for n in names if "__pycache__" in n]


def test_the_installed_package_is_the_wheels_not_the_checkout(installed):
    code = ("import uavsim, agents\nfrom uavsim.app.zoo import catalog\n"
            "print(uavsim.__file__); print(agents.__file__); print(catalog.SHIPPED_MODELS)")
    lines = _run(installed, "python", "-c", code).stdout.split()
    site = installed[0].parent
    assert all(Path(p).is_relative_to(site) for p in lines), lines
    assert not any(Path(p).is_relative_to(ROOT) for p in lines), lines
    assert Path(lines[2]).parts[-2:] == ("uavsim", "models")


def test_uavsim_models_lists_the_shipped_agents(installed):
    out = _run(installed, "uavsim", "models").stdout
    assert any(ln.startswith("mptd3-simple: ") and "capture / tracking rate: simple " in ln for ln in out.splitlines())
    assert "Recommended for drawn maps: mptd3-kT30-walls-guided-dense-softerobs" in out


def test_uavsim_demo_evaluates_and_records(installed):
    work = installed[1]
    out = _run(installed, "uavsim", "demo", "--episodes", "3", "--out", "demo/flight.gif").stdout
    assert "mptd3-simple on complex, 3 episodes: capture rate " in out and "tracking rate " in out
    assert (work / "demo" / "flight.gif").stat().st_size > 0
    assert (work / "demo" / "flight-evaluation.json").is_file()
    assert sorted(p.name for p in (work / "demo").glob("flight_ep*.png")) == [
        "flight_ep1.png", "flight_ep2.png", "flight_ep3.png"]


def test_agents_load_policy_finds_a_shipped_agent_by_name(installed):
    code = ("import numpy as np, agents\np = agents.load_policy('mptd3-simple')\n"
            "print(p.algo, p(np.zeros((2, 20), np.float32)).shape)")
    assert _run(installed, "python", "-c", code).stdout.split() == ["mptd3", "(2,", "2)"]


def test_an_agent_is_flown_with_the_map_it_trained_on(installed):
    """mptd3-kT30-walls-simple names its training map scenarios/simple-kT30-walls.json (relative to
    the checkout it trained in): read from the bundled maps, its lidar and reward are applied."""
    out = _run(installed, "uavsim", "evaluate", "mptd3-kT30-walls-simple", "--scenario", "simple",
               "--episodes", "1", "--no-progress")
    assert "with the settings it trained with: detect_walls=true, k_T=30.0" in out.stdout + out.stderr


def test_a_shipped_agent_is_fine_tuned(installed):
    out = _run(installed, "uavsim", "train", "--init-from", "mptd3-kT30-walls-simple", "--episodes", "1",
               "--no-progress", "--no-tensorboard", "--threads", "1", "--out", "run")
    assert "fine-tuning mptd3-kT30-walls-simple" in out.stdout + out.stderr
    assert (installed[1] / "run" / "checkpoint.pt").is_file()
