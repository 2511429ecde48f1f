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


def test_the_library_never_imports_the_research_scripts():
    """The research and report scripts (tools/research) run from a checkout and import the library;
    an installed uavsim has no such package, so nothing in uavsim or agents may import it."""
    bad = [f"{f.relative_to(ROOT)} imports {m}" for package in ("uavsim", "agents") for f in sources(package)
           for m, _ in imports(f) if m in ("research", "tools")]
    assert not bad, bad


# ---------------------------------------------------------------- the project's own import graph
PROJECT_PACKAGES = ("uavsim", "agents")


def project_modules() -> dict[str, Path]:
    """Dotted name -> file of every module of uavsim/ and agents/ (a package by its __init__)."""
    found = {}
    for package in PROJECT_PACKAGES:
        for f in sources(package):
            parts = f.relative_to(ROOT).with_suffix("").parts
            found[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = f
    return found


def _type_checking_only(tree: ast.AST) -> set[int]:
    """The ids of nodes under ``if TYPE_CHECKING:``: never run, so no import at run time."""
    skipped = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            skipped |= {id(n) for stmt in node.body for n in ast.walk(stmt)}
    return skipped


def project_imports(name: str, path: Path, modules: dict[str, Path]) -> list[tuple[str, list[str], int, str | None]]:
    """(imported project module, the names taken from it, line, the local name bound to the
    module by ``from pkg import submodule [as local]``) for every import in module ``name``, at
    module level or inside a function alike; ``from pkg.mod import x`` takes ``x`` from ``pkg.mod``."""
    tree = ast.parse(path.read_text(), filename=str(path))
    skipped = _type_checking_only(tree)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = []
    for node in ast.walk(tree):
        if id(node) in skipped:
            continue
        if isinstance(node, ast.Import):
            for alias in node.names:
                parts = alias.name.split(".")
                prefixes = [".".join(parts[:k]) for k in range(len(parts), 0, -1)]
                target = next((p for p in prefixes if p in modules), None)
                if target is not None:
                    found.append((target, [], node.lineno, None))
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[:len(package.split(".")) - (node.level - 1)]
                source = ".".join(base + ([node.module] if node.module else []))
            else:
                source = node.module or ""
            if source not in modules:
                continue
            taken = []
            for alias in node.names:
                if f"{source}.{alias.name}" in modules:
                    found.append((f"{source}.{alias.name}", [], node.lineno, alias.asname or alias.name))
                else:
                    taken.append(alias.name)
            if taken:
                found.append((source, taken, node.lineno, None))
    return found


def import_graph() -> dict[str, set[str]]:
    """Module -> the project modules importing it runs: the ones it names, and the packages above
    them that it is not inside itself (importing ``a.b.c`` from outside ``a.b`` runs ``a/b/__init__``)."""
    modules = project_modules()
    graph: dict[str, set[str]] = {name: set() for name in modules}
    for name, path in modules.items():
        for target, _, _, _ in project_imports(name, path, modules):
            parts = target.split(".")
            for k in range(1, len(parts) + 1):
                above = ".".join(parts[:k])
                inside = name == above or name.startswith(above + ".")
                if above in modules and above != name and (k == len(parts) or not inside):
                    graph[name].add(above)
    return graph


def import_cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The shortest cycle through each module that lies on one (breadth-first search back to it),
    each cycle once, starting at its smallest module."""
    cycles = set()
    for start in sorted(graph):
        paths = {start: [start]}
        frontier = [start]
        back = None
        while frontier and back is None:
            nxt = []
            for v in frontier:
                if start in graph[v]:
                    back = paths[v]
                    break
                for w in sorted(graph[v]):
                    if w not in paths:
                        paths[w] = paths[v] + [w]
                        nxt.append(w)
            frontier = nxt
        if back is not None:
            k = back.index(min(back))
            cycles.add(tuple(back[k:] + back[:k]))
    return [[*c, c[0]] for c in sorted(cycles)]


def test_no_import_cycles_in_the_project():
    """No two modules of uavsim/ and agents/ import each other, directly or round a circle, counting
    the imports inside functions too (a lazy import dodges the error, not the circle) and the
    package ``__init__`` an import from outside a package runs."""
    cycles = [" -> ".join(c) for c in import_cycles(import_graph())]
    assert not cycles, "import cycles:\n" + "\n".join(cycles)


def _is_private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def test_no_module_takes_a_private_name_from_another():
    """A name with a leading underscore belongs to its module: another module of the project
    neither imports it (``from x import _y``) nor reaches it (``x._y`` with ``x`` an imported module)."""
    modules = project_modules()
    bad = []
    for name, path in modules.items():
        where = path.relative_to(ROOT)
        bound: dict[str, str] = {}  # local name -> the module it stands for
        for target, taken, line, local in project_imports(name, path, modules):
            bad += [f"{where}:{line} imports {n} from {target}" for n in taken if _is_private(n)]
            if _is_private(target.rpartition(".")[2]):
                bad.append(f"{where}:{line} imports the private module {target}")
            if local is not None:
                bound[local] = target
        tree = ast.parse(path.read_text(), filename=str(path))
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                for alias in node.names:
                    top = alias.name.split(".")[0]
                    bound[alias.asname or top] = alias.name if alias.asname else top
        for node in ast.walk(tree):
            if not isinstance(node, ast.Attribute) or not _is_private(node.attr):
                continue
            chain, base = [], node.value
            while isinstance(base, ast.Attribute):
                chain.append(base.attr)
                base = base.value
            if not isinstance(base, ast.Name) or base.id not in bound:
                continue
            dotted = ".".join([bound[base.id], *reversed(chain)])
            if dotted in modules and dotted != name:
                bad.append(f"{where}:{node.lineno} reaches {dotted}.{node.attr}")
    assert not bad, "private names used across modules:\n" + "\n".join(sorted(set(bad)))


def test_only_the_dispatcher_imports_the_command_modules():
    """Commands are thin, over services; nothing but ``uavsim.app.cli`` imports ``uavsim.app.commands``
    (the library, the tools and the research scripts use the services)."""
    commands = "uavsim.app.commands"
    modules = project_modules()
    files = [f for package in ("uavsim", "agents", "tools") for f in sources(package)]
    bad = []
    for f in files:
        if f == ROOT / "uavsim" / "app" / "cli.py":
            continue
        tree = ast.parse(f.read_text(), filename=str(f))
        name = ".".join(f.relative_to(ROOT).with_suffix("").parts).removesuffix(".__init__")
        hits = [(t, line) for t, _, line, _ in project_imports(name, f, modules)
                if t == commands or t.startswith(commands + ".")]
        hits += [(n.value, n.lineno) for n in ast.walk(tree) if isinstance(n, ast.Constant)
                 and isinstance(n.value, str) and n.value.startswith(commands + ".")]
        bad += [f"{f.relative_to(ROOT)}:{line} imports {t}" for t, line in hits
                if not f.is_relative_to(ROOT / "uavsim" / "app" / "commands") or t != commands]
    assert not bad, "\n".join(sorted(set(bad)))
