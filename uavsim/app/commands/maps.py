"""``uavsim maps benchmark MODEL...``: the capture rate, the tracking rate (1 - collision - out of
bounds), collision, out of bounds and timeout against obstacle density, on a held-out suite of
generated maps (``uavsim.app.density.suite``).

Writes, under ``--out`` (default ``results/maps-benchmark-HASH/``, HASH: 8 hex digits of the suite,
episodes, episode seeding, env kwargs and models, so another benchmark gets another folder),
``benchmark.json`` (the suite, every layout's result per model, the per-density summary, the
settings each model flew with), ``benchmark.png`` (five panels against density) and
``benchmark.md`` (the tables, also printed), each atomically. A folder holding a benchmark of
other settings, or models the new one would drop, is refused unless ``--overwrite`` (``--merge``
that file to keep its models). ``--merge FILE`` with no MODEL re-renders FILE's results (its
tables, plot and summary by the current code) without flying. ``--list`` prints the suite
without flying. MODEL: a shipped model's name, a policy file, ``pursuit`` (the scripted
chaser) or ``planner`` (the pursuer that knows the map, ``uavsim.planner``: the upper bound,
flown one episode after another whatever ``--workers`` says). Torch, matplotlib and tqdm are
imported only when the command runs.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path


def register(groups) -> None:
    p = groups.add_parser("maps", help="benchmarks over generated maps (success against obstacle density)")
    verbs = p.add_subparsers(dest="maps_command", metavar="VERB", required=True)
    b = verbs.add_parser(
        "benchmark",
        help="capture / tracking / collision / out of bounds / timeout rates of models against obstacle density",
        description="Build a held-out suite of generated maps from empty to the densest at which every start "
        "remains feasible (several layouts per density, fixed seeds), fly each MODEL on every map with the lidar "
        "it trained with, and plot the capture rate, the tracking rate (1 - collision - out of bounds) and the "
        "three outcomes behind them against density with 95 % intervals over layouts. "
        "Writes benchmark.json, benchmark.png and benchmark.md under --out.",
    )
    b.add_argument("models", nargs="*", metavar="MODEL",
                   help="shipped model name (see 'uavsim models'), policy file, 'pursuit' (the scripted chaser) or "
                        "'planner' (the pursuer that knows the map: the upper bound)")
    b.add_argument("--list", action="store_true",
                   help="print the suite (densities, counts, seeds) and exit, flying nothing")
    b.add_argument("--episodes", type=_int_in(1, 100_000), default=50, metavar="N",
                   help="episodes per map and model (default 50)")
    b.add_argument("--levels", type=_int_in(2, 100), default=9, metavar="K", help="density levels (default 9)")
    b.add_argument("--layouts", type=_int_in(1, 100), default=5, metavar="L",
                   help="layouts per density level (default 5)")
    b.add_argument("--attempts", type=_int_in(1, 1000), default=10, metavar="A",
                   help="draws per layout slot until a feasible one (default 10)")
    b.add_argument("--radius-min", type=float, default=None, metavar="R", help="smallest circle radius (default 10)")
    b.add_argument("--radius-max", type=float, default=None, metavar="R", help="largest circle radius (default 25)")
    b.add_argument("--max-count", type=_int_in(0, 2000), default=None, metavar="N",
                   help="densest count to try (default: up to the feasibility boundary)")
    b.add_argument("--layout-seed", type=_int_in(0, 2 ** 31), default=None, metavar="S",
                   help="first layout seed (default 10000; the suite's seeds are held out from training)")
    b.add_argument("--episode-seed", type=_int_in(0, 2 ** 31), default=None, metavar="S",
                   help="episode i of layout slot j is reset with S + j * 100000 + i (default 12345)")
    b.add_argument("--out", default=None, metavar="DIR",
                   help="output folder (default results/maps-benchmark-HASH, HASH: 8 hex digits of the suite, "
                        "episodes, episode seed, env kwargs and models)")
    b.add_argument("--overwrite", action="store_true",
                   help="replace a benchmark in --out even when it was made with other settings or holds models "
                        "this run would drop (without it that is refused)")
    b.add_argument("--save-maps", default=None, metavar="DIR",
                   help="also write every map of the suite as a scenario JSON file here (to record a flight on it)")
    b.add_argument("--merge", default=None, metavar="FILE",
                   help="an earlier benchmark.json of the same suite: its models are kept (those named again "
                        "are flown anew) and plotted with these; with no MODEL its results are re-rendered "
                        "(tables, plot, summary) without flying")
    b.add_argument("--reference", default=None, metavar="MODEL",
                   help="the model the paired table compares every other one with, on the same layouts "
                        "(default: the first in the tables); its label as the tables show it")
    b.add_argument("--workers", type=_int_in(0, 256), default=1, metavar="W",
                   help="processes per map's episodes (default 1; 0 = one per CPU; the planner always flies in one)")
    b.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                   help="progress bars on stderr (default: when stderr is a terminal)")
    from uavsim.app.envs import kwargs as envkw

    envkw.add_argument(b)
    b.set_defaults(func=cmd_benchmark)


def _int_in(low: int, high: int):
    def parse(text: str) -> int:
        value = int(text)
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f"must be between {low} and {high}, got {value}")
        return value

    return parse


def _fail(message: str) -> int:
    print(f"uavsim maps benchmark: error: {message}", file=sys.stderr)
    return 2


def _spec(args):
    from uavsim.app.density import suite as density_suite

    kwargs = {"levels": args.levels, "layouts": args.layouts, "attempts": args.attempts, "max_count": args.max_count}
    for key in ("radius_min", "radius_max", "layout_seed"):
        if getattr(args, key) is not None:
            kwargs[key] = getattr(args, key)
    return density_suite.SuiteSpec(**kwargs)


def cmd_benchmark(args: argparse.Namespace) -> int:
    from uavsim.app.density import suite as density_suite
    from uavsim.app.density import flying as ev
    from uavsim.app.envs import kwargs as envkw

    progress = sys.stderr.isatty() if args.progress is None else args.progress
    if not args.models and not args.list and args.merge is None:
        return _fail("name at least one MODEL (a shipped name, a policy file, 'pursuit' or 'planner'), or --list, "
                     "or --merge FILE alone to re-render it")
    started = time.perf_counter()
    try:
        spec = _spec(args)
        kwargs = envkw.parse(args.env_kwargs)
        flyers = [ev.resolve_flyer(m) for m in dict.fromkeys(args.models)]  # fail fast, before the suite
        labels = [f.label for f in flyers]
        if len(set(labels)) < len(labels):
            twice = next(x for x in labels if labels.count(x) > 1)
            raise ValueError(f"two MODELs would both be named {twice!r} in the tables (a policy file is named by "
                             "its folder); give one of them from another folder")
        suite = density_suite.build_suite(spec, progress=progress)
    except ValueError as exc:
        return _fail(str(exc))
    built_s = time.perf_counter() - started
    if args.save_maps:
        _save_maps(suite, Path(args.save_maps))
    if args.list:
        print(density_suite.format_suite(suite))
        for f in flyers:
            print(f"{f.label}: flown with " + (", ".join(f"{k}={v}" for k, v in f.settings.items()) or "defaults")
                  + "".join(f"; {n}" for n in f.notes))
        return 0
    episode_seed = ev.EPISODE_SEED if args.episode_seed is None else args.episode_seed
    try:
        kept, earlier = ([], []) if args.merge is None else merged(
            Path(args.merge), suite, args.episodes, seeding(episode_seed), kwargs, [f.label for f in flyers])
        known = [d["label"] for d in kept] + [f.label for f in flyers]
        if args.reference is not None and args.reference not in known:
            raise ValueError(f"--reference {args.reference}: not among the models of this benchmark ({', '.join(known)})")
        described = kept + [f.describe() for f in flyers]
        settings = benchmark_settings(suite, args.episodes, seeding(episode_seed), kwargs, described)
        out = Path(args.out) if args.out else density_results_dir(settings)
        if not args.overwrite:
            check_out(out, settings)
        results = ev.evaluate_suite(suite, flyers, args.episodes, episode_seed=episode_seed, env_kwargs=kwargs,
                                    workers=args.workers, progress=progress)
    except ValueError as exc:
        return _fail(str(exc))
    wall = time.perf_counter() - started
    _write(out, args, suite, described, earlier + results, episode_seed, kwargs, wall, built_s)
    return 0


KIND = "uavsim maps benchmark"


def seeding(episode_seed: int) -> str:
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


def _write(out: Path, args, suite, described, results, episode_seed: int, kwargs, wall: float, built_s: float) -> None:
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
                  f"{spec.layouts} layouts each (seeds {lo}-{hi}, held out from training), {args.episodes} "
                  f"episodes per layout (episode i of layout slot j seeded {episode_seed} + j * "
                  f"{ev.SLOT_STRIDE} + i).")
    reference = getattr(args, "reference", None) or (described[0]["label"] if described else None)
    meta = {"layouts": spec.layouts, "episodes": args.episodes, "suite_line": suite_line,
            "gaps": [density_suite.median_gap(level) for level in suite.levels], "reference": reference,
            "results": results}
    table = density_plot.markdown_tables(rows, described, meta)
    data = {
        "kind": KIND,
        "arguments": {k: ([ev.portable_argument(m) for m in v] if k == "models" else ev.portable_argument(v))
                      for k, v in vars(args).items() if k != "func"},  # paths: no machine's folders
        "suite": density_suite.suite_summary(suite),
        "episodes": args.episodes,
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
    title = (f"{args.episodes} episodes x {spec.layouts} layouts per density; shaded: 95 % t-interval over layouts")
    density_plot.plot_density(rows, out / "benchmark.png", title=title,
                              references=density_plot.reference_densities())
    atomic_write_text(out / "benchmark.md", table)
    print(table, end="", flush=True)
    print(f"written {out / 'benchmark.json'}, {out / 'benchmark.png'}, {out / 'benchmark.md'} "
          f"({wall:.1f} s)", file=sys.stderr)


def _save_maps(suite, folder: Path) -> None:
    """Every layout as a scenario file, one obstacle per line."""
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
