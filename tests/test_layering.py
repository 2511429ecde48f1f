"""The layers (docs/ARCHITECTURE.md), checked statically on the sources: agents never imports
uavsim; uavsim outside uavsim/app never imports agents or torch; what the simulator imports is
in the core dependencies, everything else in an extra; and the simulator runs with torch absent."""
from __future__ import annotations

import ast
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
CORE_MODULES = {"numpy": "numpy", "pymunk": "pymunk", "gymnasium": "gymnasium", "jsonschema": "jsonschema",
                "scipy": "scipy"}
"""Import name -> distribution of what the simulator may import at module level."""
EXTRA_MODULES = {"pygame": "pygame-ce", "imageio": "imageio", "PIL": "pillow", "matplotlib": "matplotlib",
                 "mpl_toolkits": "matplotlib", "torch": "torch", "tqdm": "tqdm", "tensorboard": "tensorboard",
                 "filelock": "filelock", "ray": "ray[tune]", "rliable": "rliable", "pandas": "pandas",
                 "arch": "arch", "stable_baselines3": "stable-baselines3"}
"""Import name -> distribution of what code may import lazily (inside a function)."""


def imports(path: Path) -> list[tuple[str, bool]]:
    """(top-level module name, imported at module level) for every import in ``path``."""
    tree = ast.parse(path.read_text(), filename=str(path))
    nested = {id(n) for f in ast.walk(tree) if isinstance(f, (ast.FunctionDef, ast.AsyncFunctionDef))
              for n in ast.walk(f) if isinstance(n, (ast.Import, ast.ImportFrom))}
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names = [node.module]
        else:
            continue
        found += [(n.split(".")[0], id(node) not in nested) for n in names]
    return found


def sources(package: str, exclude: str | None = None) -> list[Path]:
    files = sorted((ROOT / package).rglob("*.py"))
    return [f for f in files if exclude is None or not f.is_relative_to(ROOT / exclude)]


def test_agents_never_imports_uavsim():
    bad = [f"{f.relative_to(ROOT)} imports {m}" for f in sources("agents") for m, _ in imports(f) if m == "uavsim"]
    assert not bad, bad


def test_the_simulator_never_imports_agents_or_torch():
    bad = [f"{f.relative_to(ROOT)} imports {m}" for f in sources("uavsim", exclude="uavsim/app")
           for m, _ in imports(f) if m in ("agents", "torch")]
    assert not bad, bad


def test_the_simulator_needs_only_the_core_dependencies():
    stdlib = set(sys.stdlib_module_names)
    for f in sources("uavsim", exclude="uavsim/app"):
        for module, top_level in imports(f):
            if module in stdlib or module in ("uavsim", "__future__"):
                continue
            where = f"{f.relative_to(ROOT)} imports {module}"
            if top_level:
                assert module in CORE_MODULES, f"{where} at module level: not a core dependency"
            else:
                assert module in CORE_MODULES or module in EXTRA_MODULES, f"{where}: in no extra"


def _requirement_names(requirements: list[str]) -> set[str]:
    import re

    return {re.split(r"[<>=!~; ]", r, maxsplit=1)[0].lower() for r in requirements}


def test_pyproject_core_has_no_torch_and_every_lazy_import_is_in_an_extra():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    core = _requirement_names(project["dependencies"])
    assert core == set(CORE_MODULES.values())
    extras = project["optional-dependencies"]
    assert "torch" in _requirement_names(extras["train"]) and "torch" not in core
    declared = set().union(*(_requirement_names(reqs) for reqs in extras.values()))
    lazily = {EXTRA_MODULES[m] for pkg in ("uavsim", "agents") for f in sources(pkg)
              for m, _ in imports(f) if m in EXTRA_MODULES}
    assert {d.split("[")[0] for d in lazily} <= {d.split("[")[0] for d in declared}
    for name in ("render", "train"):
        assert f"uavsim[{','.join(sorted(('render', 'train')))}]" in extras["all"], name


@pytest.mark.parametrize("blocked", [("torch",), ("torch", "tqdm", "tensorboard", "pygame", "matplotlib", "imageio",
                                                "PIL")])
def test_the_simulator_runs_without_torch_installed(blocked):
    """An install without the extras (``pip install .``): those modules cannot be imported at all."""
    code = (
        "import sys\n"
        f"for name in {blocked!r}: sys.modules[name] = None  # import fails, as if not installed\n"
        "import gymnasium as gym, uavsim\n"
        "env = gym.make('uavsim/Pursuit-v0', scenario='complex', noise=True)\n"
        "obs, info = env.reset(seed=0)\n"
        "for _ in range(30):\n"
        "    obs, _, term, trunc, _ = env.step(env.action_space.sample())\n"
        "    if term or trunc: obs, info = env.reset()  # stepping past the end raises\n"
        "from uavsim.app.cli import main\n"
        "assert main(['scenario', 'check', 'simple']) == 0\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert out.returncode == 0, out.stderr


def test_pyproject_lists_every_package_and_ships_the_bundled_maps():
    setuptools = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    found = {".".join(p.parent.relative_to(ROOT).parts) for pkg in ("uavsim", "agents")
             for p in (ROOT / pkg).rglob("__init__.py")}
    assert found | {"uavsim.scenarios", "uavsim.models"} == set(setuptools["packages"])
    assert setuptools["package-dir"]["uavsim.scenarios"] == "scenarios"
    assert setuptools["package-data"]["uavsim.scenarios"] == ["*.json"] and list((ROOT / "scenarios").glob("*.json"))
    assert setuptools["package-dir"]["uavsim.models"] == "models"  # the shipped agents (tests/test_wheel_install.py)


def test_a_command_without_its_extra_says_what_to_install():
    code = ("import sys\nsys.modules['torch'] = None\nfrom uavsim.app.cli import main\n"
            "sys.exit(main(['train', '--episodes', '1', '--no-progress']))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert out.returncode == 2 and "pip install 'uavsim[train]'" in out.stderr, out.stderr
