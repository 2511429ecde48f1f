"""The maps benchmark as one job (``uavsim maps benchmark``): resolve the models, build the suite,
fly every model on every map, and write ``benchmark.json``, ``benchmark.png`` and ``benchmark.md``
(each atomically) under a folder named by the settings' digest unless one is given.

A folder holding a benchmark of other settings, or models the new one would drop, is refused
unless ``overwrite``; ``merge`` keeps an earlier result file's models beside the new ones (with no
model it re-renders that file by the current code, flying nothing). Torch, matplotlib and tqdm
are imported only when a benchmark runs.
"""
from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any, NamedTuple, Sequence

KIND = "uavsim maps benchmark"
"""The ``kind`` of a benchmark result file."""


class BenchmarkError(ValueError):
    """The benchmark asked for cannot be flown (a model, the suite, ``merge``, ``out``): the message says why."""


class BenchmarkRun(NamedTuple):
    """What a benchmark run leaves for the command to show."""

    text: str
    """The tables (or, when only listing, the suite and how each model flies), ending in a newline."""
    files: tuple[Path, ...]
    """The result files written (none when only listing)."""
    wall_s: float


def run_benchmark(models: Sequence[str], spec, *, episodes: int, env_kwargs: dict[str, Any],
                  episode_seed: int | None = None, list_only: bool = False, out: str | Path | None = None,
                  overwrite: bool = False, save_maps: str | Path | None = None, merge: str | Path | None = None,
                  reference: str | None = None, workers: int = 1, progress: bool = False,
                  arguments: dict[str, Any] | None = None) -> BenchmarkRun:
    """Benchmark ``models`` (names, policy files, ``pursuit`` or ``planner``) on the suite of ``spec``
    (a ``suite.SuiteSpec``); ``arguments``: the command's flags, recorded in the result file.
    ``BenchmarkError`` before anything is flown or written when the request cannot be met."""
    from uavsim.app.density import flying as ev
    from uavsim.app.density import suite as density_suite

    started = time.perf_counter()
    try:
        flyers = [ev.resolve_flyer(m) for m in dict.fromkeys(models)]  # fail fast, before the suite
        labels = [f.label for f in flyers]
        if len(set(labels)) < len(labels):
            twice = next(x for x in labels if labels.count(x) > 1)
            raise ValueError(f"two MODELs would both be named {twice!r} in the tables (a policy file is named by "
                             "its folder); give one of them from another folder")
        suite = density_suite.build_suite(spec, progress=progress)
    except ValueError as exc:
        raise BenchmarkError(str(exc)) from None
    built_s = time.perf_counter() - started
    if save_maps:
        write_maps(suite, Path(save_maps))
    if list_only:
        lines = [density_suite.format_suite(suite)]
        lines += [f"{f.label}: flown with " + (", ".join(f"{k}={v}" for k, v in f.settings.items()) or "defaults")
                  + "".join(f"; {n}" for n in f.notes) for f in flyers]
        return BenchmarkRun("".join(line + "\n" for line in lines), (), time.perf_counter() - started)
    episode_seed = ev.EPISODE_SEED if episode_seed is None else episode_seed
    try:
        kept, earlier = ([], []) if merge is None else merged(
            Path(merge), suite, episodes, seeding(episode_seed), env_kwargs, labels)
        known = [d["label"] for d in kept] + labels
        if reference is not None and reference not in known:
            raise ValueError(f"--reference {reference}: not among the models of this benchmark ({', '.join(known)})")
        described = kept + [f.describe() for f in flyers]
        settings = benchmark_settings(suite, episodes, seeding(episode_seed), env_kwargs, described)
        out = Path(out) if out else density_results_dir(settings)
        if not overwrite:
            check_out(out, settings)
        results = ev.evaluate_suite(suite, flyers, episodes, episode_seed=episode_seed, env_kwargs=env_kwargs,
                                    workers=workers, progress=progress)
    except ValueError as exc:
        raise BenchmarkError(str(exc)) from None
    wall = time.perf_counter() - started
    table = _write(out, arguments or {}, suite, described, earlier + results, episodes, episode_seed, env_kwargs,
                   reference, wall, built_s)
    return BenchmarkRun(table, (out / "benchmark.json", out / "benchmark.png", out / "benchmark.md"), wall)


def seeding(episode_seed: int) -> str:
    """How the episodes of a benchmark are seeded, in words (recorded, and compared by ``merge``)."""
    from uavsim.app.density.flying import SLOT_STRIDE

    return f"episode i of layout slot j is reset with {episode_seed} + j * {SLOT_STRIDE} + i"


def merged(path: Path, suite, episodes: int, episode_seeding: str, kwargs: dict, labels: list[str]):
    """The models and per-layout results of an earlier run to keep: (described models, results);
    ``ValueError`` naming ``--merge`` when its suite or protocol is not this run's."""
    from uavsim.app.density.suite import suite_summary

    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise ValueError(f"--merge {path}: {exc}") from None
    if not isinstance(data, dict) or data.get("kind") != KIND:
        raise ValueError(f"--merge {path}: not a '{KIND}' result file")
    mine = suite_summary(suite)

    def layouts(levels):
        return [[(x["seed"], [list(c) for c in x["obstacles"]]) for x in lv["layouts"]] for lv in levels]

    checks = (("suite.spec", data.get("suite", {}).get("spec"), mine["spec"]),
              ("suite.levels", layouts(data.get("suite", {}).get("levels", [])), layouts(mine["levels"])),
              ("episodes", data.get("episodes"), episodes),
              ("episode_seeding", data.get("episode_seeding"), episode_seeding),
              ("env_kwargs", data.get("env_kwargs"), kwargs))
    for name, theirs, ours in checks:
        if theirs != ours:
            shown = repr(theirs) if len(repr(theirs)) < 200 else "other layouts"
            raise ValueError(f"--merge {path}: its {name} is not this run's ({shown} there); "
                             "give the flags that run was given")
    kept = [m for m in data.get("models", []) if m.get("label") not in labels]
    results = [_with_tracking(r) for r in data.get("results", []) if r.get("model") not in labels]
    return kept, results


def _with_tracking(result: dict) -> dict:
    """A layout's result with its tracking rate (from its outcome counts when it was written before
    the rate was recorded)."""
    from uavsim.app.density.flying import layout_rate

    if "tracking" in result:
        return result
    out = {}
    for k, v in result.items():  # the same key order as a new result: tracking after success
        out[k] = v
        if k == "success":
            out["tracking"] = layout_rate(result, "tracking")
    return out


def benchmark_settings(suite, episodes: int, episode_seeding: str, kwargs: dict, described: list[dict]) -> dict:
    """What decides a benchmark's results: the suite, the protocol, the env kwargs and the models."""
    from uavsim.app.density.suite import suite_summary

    return {"suite": suite_summary(suite)["spec"], "episodes": episodes, "episode_seeding": episode_seeding,
            "env_kwargs": kwargs, "models": sorted(m["label"] for m in described)}


def _settings_of(data: dict) -> dict:
    return {"suite": (data.get("suite") or {}).get("spec"), "episodes": data.get("episodes"),
            "episode_seeding": data.get("episode_seeding"), "env_kwargs": data.get("env_kwargs"),
            "models": sorted(m.get("label") for m in data.get("models", []))}


def check_out(out: Path, settings: dict) -> None:
    """``ValueError`` when ``out`` holds a benchmark of other settings, or one whose models this run
    would drop: writing would lose them without a word. A benchmark this run extends (the same
    settings, its models kept: ``--merge`` it) may be replaced."""
    path = out / "benchmark.json"
    if not path.exists():
        return
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        theirs = _settings_of(data) if isinstance(data, dict) and data.get("kind") == KIND else None
    except (OSError, ValueError):
        theirs = None
    if theirs is None:
        raise ValueError(f"--out {out}: its benchmark.json is not a '{KIND}' result; give another --out, or "
                         "--overwrite to replace it")
    diffs = [f"its {k} is not this run's" for k in ("suite", "episodes", "episode_seeding", "env_kwargs")
             if theirs[k] != settings[k]]
    dropped = [m for m in theirs["models"] if m not in settings["models"]]
    if dropped:
        diffs.append(f"it holds {', '.join(dropped)}, which this run would drop (--merge {path} keeps them)")
    if diffs:
        raise ValueError(f"--out {out}: holds a benchmark of other settings ({'; '.join(diffs)}); give another "
                         "--out, or --overwrite to replace it")


def density_results_dir(settings: dict) -> Path:
    """``results/maps-benchmark-HASH`` (HASH: ``evaluation.settings_digest`` of ``benchmark_settings``)."""
    from uavsim.app.evaluation.results import settings_digest
    from uavsim.app.envs import RESULTS_DIR

    return RESULTS_DIR / f"maps-benchmark-{settings_digest(settings)}"


def _write(out: Path, arguments: dict, suite, described, results, episodes: int, episode_seed: int, kwargs,
           reference: str | None, wall: float, built_s: float) -> str:
    """Write the three result files; -> the tables (``benchmark.md``'s text)."""
    from agents.fileio import atomic_write_json, atomic_write_text
    from uavsim.app.density import suite as density_suite
    from uavsim.app.plots import density as density_plot
    from uavsim.app.density import flying as ev

    rows = ev.aggregate(results)
    spec = suite.spec
    lo, hi = spec.seed_range
    top = ("the densest at which every start stays feasible" if spec.max_count is None
           else f"--max-count {spec.max_count}")
    suite_line = (f"Suite: {len(suite.levels)} densities from 0 to {suite.max_count} circles (radius "
                  f"{spec.radius_min:g}-{spec.radius_max:g}; {top}), "
                  f"{spec.layouts} layouts each (seeds {lo}-{hi}, held out from training), {episodes} "
                  f"episodes per layout (episode i of layout slot j seeded {episode_seed} + j * "
                  f"{ev.SLOT_STRIDE} + i).")
    reference = reference or (described[0]["label"] if described else None)
    meta = {"layouts": spec.layouts, "episodes": episodes, "suite_line": suite_line,
            "gaps": [density_suite.median_gap(level) for level in suite.levels], "reference": reference,
            "results": results}
    table = density_plot.markdown_tables(rows, described, meta)
    data = {
        "kind": KIND,
        "arguments": {k: ([ev.portable_argument(m) for m in v] if k == "models" else ev.portable_argument(v))
                      for k, v in arguments.items()},  # paths: no machine's folders
        "suite": density_suite.suite_summary(suite),
        "episodes": episodes,
        "episode_seeding": seeding(episode_seed),
        "interval": "95 % t-interval over layouts: mean +- t(0.975, L-1) s / sqrt(L) of the layout rates, "
                    "clipped to [0, 1]",
        "env_kwargs": kwargs,
        "models": described,
        "summary": rows,
        "results": results,
        "wall_s": round(wall, 3),
        "suite_build_s": round(built_s, 3),
    }
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_json(out / "benchmark.json", data)
    title = (f"{episodes} episodes x {spec.layouts} layouts per density; shaded: 95 % t-interval over layouts")
    density_plot.plot_density(rows, out / "benchmark.png", title=title,
                              references=density_plot.reference_densities())
    atomic_write_text(out / "benchmark.md", table)
    return table


def write_maps(suite, folder: Path) -> None:
    """Every layout of ``suite`` as a scenario file in ``folder``, one obstacle per line."""
    from agents.fileio import atomic_write_text
    from uavsim.app.density.suite import layout_doc

    for layout in suite.layouts():
        doc = layout_doc(layout.obstacles, suite.spec, layout.count, layout.seed)
        atomic_write_text(folder / f"{layout.name}.json", map_text(doc))


def map_text(doc: dict) -> str:
    """A scenario dict as JSON with one obstacle per line."""
    head = {k: v for k, v in doc.items() if k != "obstacles"}
    text = json.dumps(head, indent=2)[:-2]
    rows = ",\n".join("    " + json.dumps(o) for o in doc.get("obstacles", []))
    return text + ',\n  "obstacles": [\n' + rows + ("\n" if rows else "") + "  ]\n}\n"
