"""The text ``tools/reproduce.py`` writes: the reproduction's model cards and docs/RESULTS.md,
from the run folders and result files of ``research.layout``."""
from __future__ import annotations

import csv
import json
import platform
from pathlib import Path

from research import layout as L
from research.experiments import EXPERIMENTS, GIF_EPISODES, PAPER_EXPERIMENTS
from uavsim.app.sweep.arms import PAPER
from uavsim.app.zoo import cards
from uavsim.app.evaluation.results import pct
from uavsim.app.zoo.cards import training_summary


def _trained_on(exp) -> str:
    return "a map family" if "family" in exp.scenario else "the simple map"


def _clipping(config: dict) -> str:
    """How an MPTD3 run clipped its critic's gradient, in a card's title: by total norm, one reading
    of Sec. 4.3, which the reproduction runs pin (element-wise by value, the paper's wording, is
    the default config); "" for value clipping and for TD3, which does not clip."""
    agent = config.get("agent_config", {})
    if config.get("algo") == "mptd3" and agent.get("grad_clip_mode") == "norm":
        return (f"gradient clipping by total norm at {agent.get('grad_clip')} (not the default config, which clips "
                "by value: mptd3-simple)")
    return ""


def experiment_card(name: str, seed: int, config: dict, summary: dict, evals: dict) -> str:
    """The MODEL_CARD.md of an experiment's shipped agent (``cards.model_card``): its title, the
    reproduction's command and the run's training and tests."""
    exp = EXPERIMENTS[name]
    algo, noise = exp.algo, exp.noise
    scenario = exp.scenario if exp.scenario.endswith(".json") else f"scenarios/{exp.scenario}.json"
    said = [s for s in (_clipping(config), f"ablation: {exp.ablation}" if exp.ablation else "") if s]
    title = (f"{algo.upper()} pursuer, trained on {_trained_on(exp)}{' with lidar noise' if noise else ''}"
             + (f" — {'; '.join(said)}" if said else ""))
    about = ["Actor network only (20 -> 400 -> 300 -> 2, ReLU, tanh), as written by `agents.export_actor`;",
             "load it with `agents.load_policy(\"actor.pt\")` or pass it to `uavsim evaluate` / `uavsim record`."]
    training = [
        f"- command: `python tools/reproduce.py train {name} --seed {seed}` "
        f"(= `uavsim train --algo {algo} --scenario {exp.scenario}{' --noise' if noise else ''} --seed {seed}"
        + "".join(f" --set {item}" for item in exp.agent) + "`)",
        f"- scenario: `{scenario}`; lidar noise: {'on (sigma 0.05)' if noise else 'off'}",
        f"- seed: {seed}; episodes: {summary['episodes']}; env steps: {summary['total_steps']:,}",
        f"- wall-clock: {summary['wall_time_s'] / 60:.1f} min on a 2-core CPU ({platform.processor() or platform.machine()})",
    ]
    return cards.model_card(title, about, training, summary=summary, config=config, evals=evals,
                            eval_seed=L.EVAL_SEED, empty="(not evaluated yet)", shipped_as=L.model_dir(name))


CURVES = (
    ("curves-simple", ("td3", "mptd3"), "TD3 vs MPTD3, simple map, no noise (cf. Figs. 6, 7)"),
    ("curves-noise", ("mptd3", "mptd3-noise"), "MPTD3 with and without lidar noise (cf. Figs. 9, 10)"),
    ("curves-ablations", ("mptd3", "mptd3-kT30", "mptd3-kT30-walls"), "MPTD3 and the two ablations (beyond the paper; with k_T = 30 their returns are on another scale: compare steps and success)"),
)
GIF_AGENT = "mptd3"
"""The GIFs' file-name part (``flight-mptd3-*.gif``)."""
GIF_MODEL = "mptd3-simple"
"""The agent the GIFs show: the shipped default (the default config's value clipping, the demo's
agent), flown by name."""


def _eval_rows(names: list[str], seed: int, paper_column: bool) -> list[str]:
    rows = []
    for name in names:
        for label, scenario, noise in L.eval_grid(name):
            p = L.eval_path(name, seed, label, noise)
            if not p.exists():
                continue
            e = json.loads(p.read_text())
            paper = f" {PAPER.get((name, label, noise), '—')} |" if paper_column else ""
            rows.append(f"| {name} | {Path(scenario).stem} | {'yes' if noise else 'no'} | **{pct(e['success_rate'])}** |{paper} "
                        f"{pct(e['collision_rate'])} | {pct(e['out_of_bounds_rate'])} | {pct(e['timeout_rate'])} | "
                        f"{e['mean_steps']:.1f} | {e.get('meta', {}).get('trained_episodes', '?')} |")
    return rows


def _med(summary: dict, key: str, spec: str = ".1f") -> str:
    s = summary.get(key) or {}
    return "—" if s.get("median") is None else f"{s['median']:{spec}} [{s['min']:{spec}}, {s['max']:{spec}}]"


def _diagnose_md(trained: list[str], seed: int) -> list[str]:
    """The tables of tools/diagnose_reward.py's results (RESULTS.md's findings 1 and 2 cite them)."""
    found = [(n, Path(dict(EXPERIMENTS[n].test_maps)[label]).stem, json.loads(L.diagnose_path(n, seed, label).read_text()))
             for n in trained for label, _ in L.DIAGNOSE_MAPS if L.diagnose_path(n, seed, label).exists()]
    if not found:
        return []
    lines = ["### Why the timeouts: following vs chasing (tools/diagnose_reward.py)", "",
             "Every timed-out test episode (no noise, the same 1000 episodes as the table above) is replayed",
             "bit-exactly to step 250 and branched: the agent *follows* on to the time limit, or a plain",
             "pure-pursuit controller (full throttle, turn at the Eq. 7 limit towards the evader, no avoidance)",
             "*chases*. Returns are discounted (gamma 0.99) from step 250, plus the critic's bootstrap min Q where",
             "the branch is cut by the time limit, as in the TD3 target. Medians [min, max]. The k_T columns",
             "rescale only the terminal reward of the same two behaviours (critic and policy unchanged).", "",
             "| agent | map | timeouts | chase captures | steps to capture | G follow | G chase | chase better at k_T = 10 / 20 / 30 | critic min Q, step 250 |",
             "|---|---|---|---|---|---|---|---|---|"]
    for name, label, d in found:
        b = d["branches"]
        if not b.get("states"):
            lines.append(f"| {name} | {label} | 0 | — | — | — | — | — | — |")
            continue
        better = " / ".join(pct(b["chase_beats_follow_by_k_T"][k]) for k in sorted(b["chase_beats_follow_by_k_T"], key=float))
        lines.append(f"| {name} | {label} | {b['states']} | {pct(b['chase_capture_fraction'])} | "
                     f"{_med(b, 'chase_steps_to_capture', '.0f')} | {_med(b, 'G_follow')} | {_med(b, 'G_chase')} | "
                     f"{better} | {_med(b, 'q_pi_at_branch')} |")
    exits = [(n, label, d["exits"]["summary"]) for n, label, d in found if d.get("exits")]
    if exits:
        lines += ["", "### Where they leave the arena (tools/diagnose_reward.py --exits)", "",
                  "At the step each out-of-bounds test episode ends. Medians [min, max].", "",
                  "| agent | map | exits | obstacle surface within r_cap | its distance | that obstacle's gap to the wall | "
                  "every ray read clear | crossing angle (deg) | evader distance |",
                  "|---|---|---|---|---|---|---|---|---|"]
        for name, label, e in exits:
            lines.append(f"| {name} | {label} | {e['exits']} | {pct(e['obstacle_within_lidar_range_fraction'])} | "
                         f"{_med(e, 'nearest_obstacle_surface')} | {_med(e, 'nearest_obstacle_wall_gap')} | "
                         f"{pct(e['last_obs_lidar_all_clear_fraction'])} | {_med(e, 'crossing_angle_deg', '.0f')} | "
                         f"{_med(e, 'evader_distance')} |")
    return lines + [""]


def _study_lines() -> list[str]:
    from research.study_report import study_md

    figure = L.RESULTS / f"{L.STUDY_CURVES}.png"
    folders = L.study_folders()
    return study_md(folders, shown=[L.rel(f) for f in folders],
                    figure=f"results/{figure.name}" if figure.exists() else None) if L.STUDY.exists() else []


VERIFY_FILE = "verify.json"
"""``tools/reproduce.py verify --summary``'s record in docs/results/: what re-running every
committed test found (``uavsim.app.evaluation.verify.summary_record``). Records named ``verify-*.json``
beside it are re-runs with OpenBLAS told to use another CPU's kernels (``OPENBLAS_CORETYPE``)."""


KERNELS = {"Haswell": "AVX2 with fused multiply-add", "Sandybridge": "AVX without fused multiply-add",
           "Prescott": "SSE3"}
"""What OpenBLAS's kernels for a CPU use, as RESULTS names them."""


def _moves(stats: dict) -> str:
    """"N episodes ended at another step with the same outcome, M with another: ..."."""
    from uavsim.app.evaluation.results import LETTER_OUTCOMES

    other = stats["other_outcome"]
    flipped = sum(other.values())
    said = (f"{stats['same_outcome_other_steps']} episode{'s' if stats['same_outcome_other_steps'] != 1 else ''} "
            f"ended at another step with the same outcome and {flipped} with another")
    named = [f"episode {d['index']} of `{Path(d['file']).name}`, {LETTER_OUTCOMES.get(d['old'][0], '?').replace('_', ' ')} "
             f"at step {d['old'][1]} → {LETTER_OUTCOMES.get(d['new'][0], '?').replace('_', ' ')} at step {d['new'][1]}"
             for d in stats["flipped"][:3]]
    counted = other.get("outcome counts moved", 0)
    if counted:
        named.append(f"{counted} in the outcome counts of files without a per-episode record")
    return said + (f" ({'; '.join(named)})" if named else "") + \
        f"; at most {stats['most_in_one_file']} episodes differ in one file of {stats['episodes']}"


def cpu_paragraph(results: Path) -> list[str]:
    """What to expect on another CPU: why figures can move, and by how much they moved when the
    committed eval files were re-run (``VERIFY_FILE`` and its ``verify-*.json``; without them,
    the reason alone)."""
    from uavsim.app.evaluation.verify import record_stats

    lines = ["**On another CPU.** The env's seeded episodes are the same on every machine, but the actor's",
             "matrix products round differently on CPUs with other vector units (AVX2, AVX-512) or another",
             "BLAS, so an action can differ in its last bits, and an episode that ends close to a threshold",
             "(a capture near the time limit, a turn at the border) can end otherwise."]
    records = []
    for path in [results / VERIFY_FILE, *sorted(results.glob("verify-*.json"))]:
        try:
            record = json.loads(path.read_text())
            records.append({**record, "stats": record_stats(record), "name": path.name})
        except (OSError, ValueError, KeyError, TypeError):
            if path.name == VERIFY_FILE:
                return lines + ["Expect a figure measured elsewhere to move by a few episodes in 1000.", ""]
    if not records:
        return lines + ["Expect a figure measured elsewhere to move by a few episodes in 1000.", ""]
    main, *others = records
    st = main["stats"]
    said = (f"Re-running all {st['files']} committed eval files with today's code on {main['measured_on']} "
            f"(`python tools/reproduce.py verify`, which compares them episode by episode; its record: "
            f"`docs/results/{VERIFY_FILE}`) gave {st['files'] - st['moved']} of them exactly as recorded"
            + ("" if any(f["per_episode"] for f in main["files"]) else
               " (their outcome counts and mean steps: they had no per-episode record yet)"))
    if st["moved"]:
        changes = []
        for f in st["moved_files"]:
            what = ", ".join(f"{o.replace('_', ' ')} {a} → {b}" for o, (a, b) in f["counts"].items())
            changes.append(f"`{f['file']}`" + (f" ({what})" if what else ""))
        said += f"; {st['moved']} moved: " + "; ".join(changes) + ". Those files now hold the figures measured here"
    lines.append(said + ".")
    for other in others:
        so = other["stats"]
        kernel = other.get("openblas_coretype") or "another CPU"
        what = f", {KERNELS[kernel]}" if kernel in KERNELS else ""
        lines.append(f"The same machine with OpenBLAS made to use its kernels for {kernel} (`OPENBLAS_CORETYPE={kernel}`"
                     f"{what}), which round the products as such a CPU does: of {so['files']} files re-run "
                     f"(`docs/results/{other['name']}`), {so['moved']} moved; {_moves(so)}.")
    lines += ["Expect figures measured on another CPU to move by a few episodes in 1000, mostly in the steps an "
              "episode takes and so in mean steps; each eval file names the CPU that measured it (`meta.measured_on`) "
              "and records every episode (`per_episode`), so `verify` names the episodes that differ.", ""]
    return lines


PHASE = 250
"""Episodes per block in the training-phase table of RESULTS.md."""


def phases(metrics: Path) -> list[dict]:
    """Outcome counts and the mean length of captured episodes per block of PHASE episodes."""
    rows = list(csv.DictReader(metrics.open()))
    blocks = []
    for lo in range(0, len(rows), PHASE):
        block = rows[lo:lo + PHASE]
        caps = [int(r["steps"]) for r in block if r["outcome"] == "captured"]
        count = {o: sum(r["outcome"] == o for r in block) for o in ("timeout", "out_of_bounds", "collision")}
        blocks.append({"first": lo + 1, "last": lo + len(block), "success": len(caps) / len(block),
                       "capture_steps": sum(caps) / len(caps) if caps else float("nan"), **count})
    return blocks


def results_md(seed: int, trained: list[str]) -> str:
    head = "| agent (trained on simple) | test map | noise | ours |"
    ablation_head = "| agent (trained on the map named above) | test map | noise | ours |"
    tail = " collision | out of bounds | timeout | mean steps | trained episodes |"
    lines = ["# Reproducing MPTD3 (Sec. 5 of the paper)", "",
             "Made by `python tools/reproduce.py report` from the runs in `runs/repro/` and the evaluation",
             "files in `docs/results/`. Every number below is measured; nothing is copied from the paper",
             "except the column labelled *paper*. Each agent is the last checkpoint of its run (no checkpoint",
             f"picking), tested once for 1000 episodes with the deterministic policy, test episode i reset with seed {L.EVAL_SEED} + i.", "",
             *cpu_paragraph(L.RESULTS),
             *_study_lines(),
             "## Test success rates (the paper's experiments, one seed per row)", "",
             head + " paper |" + tail, "|---" * 10 + "|"]
    lines += _eval_rows([n for n in trained if n in PAPER_EXPERIMENTS], seed, paper_column=True)
    ablations = [n for n in trained if n not in PAPER_EXPERIMENTS]
    if ablations:
        lines += ["", "## Beyond the paper: ablations", "",
                  "Same algorithm, hyperparameters and seed as the `mptd3` row; each changes its training scenario",
                  "file only. Not the paper's setting, so they are kept out of the table above.", ""]
        lines += [f"- `{n}`: {EXPERIMENTS[n].ablation}; trained on `{EXPERIMENTS[n].scenario}`, tested on "
                  + ", ".join(f"`{sc}`" for _, sc in EXPERIMENTS[n].test_maps) for n in ablations]
        lines += ["", ablation_head + tail, "|---" * 9 + "|"]
        lines += _eval_rows(ablations, seed, paper_column=False)
    lines += ["", "## Training", "",
              "| run | episodes | env steps | wall-clock | final success (last 100) | 90 % reached | 95 % reached |",
              "|---|---|---|---|---|---|---|"]
    for name in trained:
        s = training_summary(L.run_dir(name, seed))

        def ms(m):
            return "not reached" if m is None else (
                f"ep {m['episode']}, {m['total_steps']:,} steps, {m['wall_time_s'] / 60:.1f} min")

        lines.append(f"| {name} (seed {seed}) | {s['episodes']} | {s['total_steps']:,} | {s['wall_time_s'] / 60:.1f} min | "
                     f"{pct(s['final_success_rate'])} | {ms(s['milestones']['90%'])} | {ms(s['milestones']['95%'])} |")
    lines += ["", "Wall-clock is the trainer's own clock (cumulative across resumes) on this project's 2-core CPU",
              "machine, shared by two or more runs at a time; treat it as an upper bound.", "",
              "### Training outcomes by phase (blocks of %d episodes)" % PHASE, "",
              "| run | episodes | success | mean steps of captures | timeout | out of bounds | collision |",
              "|---|---|---|---|---|---|---|"]
    for name in trained:
        for block in phases(L.run_dir(name, seed) / "metrics.csv"):
            lines.append(f"| {name} | {block['first']}–{block['last']} | {pct(block['success'])} | "
                         f"{block['capture_steps']:.0f} | {block['timeout']} | {block['out_of_bounds']} | "
                         f"{block['collision']} |")
    lines.append("")
    lines += _diagnose_md(trained, seed)
    for group, _, title in CURVES:
        if (L.RESULTS / f"{group}.png").exists():
            lines += [f"### {title}", "", f"![{title}](results/{group}.png)", ""]
    for scenario in ("simple", "complex"):
        gif = L.RESULTS / f"flight-{GIF_AGENT}-{scenario}.gif"
        if gif.exists():
            lines += [f"### {GIF_AGENT.upper()} in the {scenario} map", "",
                      f"The shipped `{GIF_MODEL}`: {GIF_EPISODES} consecutive episodes from seed 7, as they came "
                      "(the HUD names each outcome; "
                      f"final frames with the whole path: `{gif.stem}_ep*.png`).", "",
                      f"![{gif.stem}](results/{gif.name})", ""]
    notes = L.RESULTS / "NOTES.md"
    if notes.exists():
        lines += [notes.read_text()]
    return "\n".join(lines) + "\n"


