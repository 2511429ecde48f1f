"""Why an agent times out or leaves the arena (findings 1 and 2 of docs/RESULTS.md): does the
reward pay more for following the evader than for capturing it, and does the pursuer leave the
arena without any lidar cue?

Each timed-out test episode (seeded as ``uavsim evaluate``) is replayed bit for bit to a branch
step and run on twice: by the policy (follow) and by a plain pure-pursuit controller (chase).
Their returns, as the trainer's target computes them (the critic's bootstrap at a timeout), are
compared, also under other terminal rewards k_T; ``--exits`` describes where each out-of-bounds
episode ended. docs/RESULTS.md gives the method beside its tables ("Why the timeouts", "Where
they leave the arena"); every replay is checked against the recording, and
tests/test_diagnose_reward.py checks the premises (a seeded env replays, the evader ignores the
pursuer).

    python tools/diagnose_reward.py CHECKPOINT [--scenario simple] [--episodes 1000] [--exits] [--out FILE.json]
"""
from __future__ import annotations

import argparse
import math
import statistics
import sys
from collections import Counter
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from research.diagnose_replay import (CHASE_DESCRIPTION, Episode, MinQ, Policy, ReplayMismatch, crossing_angle_deg,
                                      discounted_return, evaluate, fraction, nearest_obstacle, replay_actions,
                                      replay_to, rescale_terminal, run_episode, stats, wall_gap)
from agents.fileio import atomic_write_json
from uavsim.app.evaluation.results import SEEDING, numpy_actor
from uavsim.policies import PursuitPolicy, pure_pursuit

DEFAULT_K_T = (10.0, 20.0, 30.0)

# ----------------------------------------------------------------------------- the branches
def branch_returns(branch: Episode, gamma: float, policy: Policy, min_q: MinQ, factors: Sequence[float]) -> dict:
    """G (and G for each terminal factor) of a branch run from its first state, bootstrapped with
    minQ(s_end, pi(s_end)) only when it ended by timeout (truncation)."""
    truncated = branch.outcome == "timeout"
    bootstrap = min_q(branch.obs[-1], policy(branch.obs[-1])) if truncated else None
    terminal = [t["terminal"] for t in branch.terms]
    by_factor = [discounted_return(rescale_terminal(branch.rewards, terminal, f), gamma, bootstrap) for f in factors]
    return {"G": discounted_return(branch.rewards, gamma, bootstrap), "G_by_k_T": by_factor,
            "bootstrap_q": bootstrap,
            "bootstrap_part": None if bootstrap is None else gamma ** branch.steps * bootstrap}


def diagnose_state(env, ep: Episode, step: int, policy: Policy, min_q: MinQ, gamma: float,
                   chaser: PursuitPolicy, factors: Sequence[float]) -> dict[str, Any]:
    """Both branches from step ``step`` of the timed-out episode ``ep``: one record."""
    obs, info = replay_to(env, ep, step)
    follow = run_episode(env, lambda o, _i: policy(o), obs, info)
    tail = ep.actions[step:]
    if follow.steps != len(tail) or follow.outcome != ep.outcome or not all(
            np.array_equal(a, b) for a, b in zip(follow.actions, tail)):
        raise ReplayMismatch(f"episode {ep.index}: the re-simulated follow branch differs from the recorded tail")

    obs, info = replay_to(env, ep, step)
    chase = run_episode(env, lambda _o, i: chaser.from_state(i["pursuer"], i["evader"]), obs, info)
    # the evader must not notice the change of pursuer (same states as in the recorded episode)
    evader_dev = max((float(np.max(np.abs(np.subtract(e, ep.evader[step + k]))))
                      for k, e in enumerate(chase.evader)), default=0.0)

    f_ret = branch_returns(follow, gamma, policy, min_q, factors)
    c_ret = branch_returns(chase, gamma, policy, min_q, factors)
    record: dict[str, Any] = {
        "episode": ep.index, "branch_step": step,
        "distance_at_branch": math.hypot(info["evader"][0] - info["pursuer"][0], info["evader"][1] - info["pursuer"][1]),
        "q_pi_at_branch": min_q(obs, policy(obs)),
        "q_chase_at_branch": min_q(obs, chase.actions[0]),
        "follow": {"steps": follow.steps, "outcome": follow.outcome, **f_ret,
                   "mean_reward_per_step": statistics.fmean(follow.rewards),
                   "mean_terms_per_step": {k: statistics.fmean(t[k] for t in follow.terms) for k in follow.terms[0]},
                   "distance_at_end": math.hypot(follow.evader[-1][0] - follow.pursuer[-1][0],
                                                 follow.evader[-1][1] - follow.pursuer[-1][1])},
        "chase": {"steps": chase.steps, "outcome": chase.outcome, **c_ret},
        "chase_evader_max_deviation": evader_dev,
    }
    if chase.outcome == "captured":
        s, a = chase.obs[-2], chase.actions[-1]  # the state one step before the capture
        record["chase"]["q_chase_before_capture"] = min_q(s, a)
        a_pi = policy(s)
        record["chase"]["q_pi_before_capture"] = min_q(s, a_pi)
        # would pi's own action have captured from there too? (replay the chase, then step pi)
        env_obs, _ = replay_actions(env, ep.rng, [*ep.actions[:step], *chase.actions[:-1]], label=f"episode {ep.index}")
        if not np.array_equal(env_obs, s):
            raise ReplayMismatch(f"episode {ep.index}: replayed chase differs one step before its capture")
        record["chase"]["pi_captures_before_capture"] = env.step(a_pi)[4]["outcome"] == "captured"
        record["chase"]["last_reward"] = chase.rewards[-1]
    return record


def summarize_branches(records: list[dict], k_T: float, k_T_values: Sequence[float]) -> dict[str, Any]:
    captured = [r for r in records if r["chase"]["outcome"] == "captured"]
    beats = {}
    for j, kt in enumerate(k_T_values):
        beats[f"{kt:g}"] = fraction([r["chase"]["G_by_k_T"][j] > r["follow"]["G_by_k_T"][j] for r in records])
    terms = records[0]["follow"]["mean_terms_per_step"].keys() if records else []
    return {
        "states": len(records),
        "chase_outcomes": dict(Counter(r["chase"]["outcome"] for r in records)),
        "chase_capture_fraction": fraction([r["chase"]["outcome"] == "captured" for r in records]),
        "chase_steps_to_capture": stats([r["chase"]["steps"] for r in captured]),
        "distance_at_branch": stats([r["distance_at_branch"] for r in records]),
        "G_follow": stats([r["follow"]["G"] for r in records]),
        "G_chase": stats([r["chase"]["G"] for r in records]),
        "G_chase_minus_follow": stats([r["chase"]["G"] - r["follow"]["G"] for r in records]),
        "follow_bootstrap_part": stats([r["follow"]["bootstrap_part"] for r in records]),
        "follow_mean_reward_per_step": stats([r["follow"]["mean_reward_per_step"] for r in records]),
        "follow_mean_terms_per_step": {k: statistics.fmean(r["follow"]["mean_terms_per_step"][k] for r in records)
                                       for k in terms},
        "follow_distance_at_end": stats([r["follow"]["distance_at_end"] for r in records]),
        "q_pi_at_branch": stats([r["q_pi_at_branch"] for r in records]),
        "q_chase_at_branch": stats([r["q_chase_at_branch"] for r in records]),
        "q_chase_before_capture": stats([r["chase"]["q_chase_before_capture"] for r in captured]),
        "q_pi_before_capture": stats([r["chase"]["q_pi_before_capture"] for r in captured]),
        "q_pi_above_chase_before_capture_fraction": fraction(
            [r["chase"]["q_pi_before_capture"] > r["chase"]["q_chase_before_capture"] for r in captured]),
        "pi_captures_before_capture_fraction": fraction([r["chase"]["pi_captures_before_capture"] for r in captured]),
        "chase_last_reward_at_capture": stats([r["chase"]["last_reward"] for r in captured]),
        "chase_beats_follow_by_k_T": beats,
        "chase_evader_max_deviation": max((r["chase_evader_max_deviation"] for r in records), default=0.0),
        "k_T_of_scenario": k_T,
    }


# ----------------------------------------------------------------------------- exits
def exit_record(ep: Episode, r_cap: float, width: float, height: float) -> dict[str, Any]:
    """What the pursuer had around it when it left the arena (``ep.outcome == "out_of_bounds"``)."""
    px, py, v, theta = ep.pursuer[-1]
    ex, ey = ep.evader[-1][0], ep.evader[-1][1]
    obstacles = ep.obstacles if ep.obstacles is not None else np.zeros((0, 3))
    d_obs, i_obs = nearest_obstacle(px, py, obstacles)
    last_lidar = ep.lidar[-2]  # what the policy saw when it chose the exiting action (true distances)
    return {"episode": ep.index, "steps": ep.steps, "pursuer": [px, py, v, theta],
            "nearest_obstacle_surface": d_obs, "obstacle_within_lidar_range": bool(d_obs <= r_cap),
            "nearest_obstacle_wall_gap": None if i_obs is None else wall_gap(obstacles[i_obs], width, height),
            "last_obs_lidar_all_clear": bool(np.all(np.asarray(last_lidar) >= r_cap)),
            "crossing_angle_deg": crossing_angle_deg(px, py, theta, width, height), "speed": v,
            "evader_distance": math.hypot(ex - px, ey - py),
            "evader_wall_distance": min(ex, width - ex, ey, height - ey)}


def summarize_exits(records: list[dict]) -> dict[str, Any]:
    return {
        "exits": len(records),
        "nearest_obstacle_surface": stats([r["nearest_obstacle_surface"] for r in records]),
        "obstacle_within_lidar_range_fraction": fraction([r["obstacle_within_lidar_range"] for r in records]),
        "nearest_obstacle_wall_gap": stats([r["nearest_obstacle_wall_gap"] for r in records
                                            if r["nearest_obstacle_wall_gap"] is not None]),
        "last_obs_lidar_all_clear_fraction": fraction([r["last_obs_lidar_all_clear"] for r in records]),
        "crossing_angle_deg": stats([r["crossing_angle_deg"] for r in records if r["crossing_angle_deg"] is not None]),
        "speed": stats([r["speed"] for r in records]),
        "evader_distance": stats([r["evader_distance"] for r in records]),
        "evader_wall_distance": stats([r["evader_wall_distance"] for r in records]),
        "steps": stats([r["steps"] for r in records]),
    }


# ----------------------------------------------------------------------------- driver
def critic_min_q(agent) -> MinQ:
    """minQ(obs, action in env units) from a TD3/MPTD3 agent's online twin critic."""
    import torch

    @torch.inference_mode()
    def min_q(obs: np.ndarray, action: np.ndarray) -> float:
        o = torch.as_tensor(np.asarray(obs, np.float32)).unsqueeze(0)
        a = torch.as_tensor(agent.normalize_action(action)).unsqueeze(0)
        return float(agent.critic(o, a).min(dim=0).values[0])

    return min_q


def diagnose(env, policy: Policy, min_q: MinQ, *, gamma: float, episodes: int, seed: int, branch_step: int,
             k_T_values: Sequence[float] = DEFAULT_K_T, exits: bool = False, progress: bool = False) -> dict[str, Any]:
    """The whole measurement as a JSON-ready dict: the evaluation's outcome counts, both branches of
    every timeout at ``branch_step`` and their summary, and with ``exits`` the out-of-bounds exits."""
    sc = env.unwrapped.scenario
    max_steps = int(sc.episode.max_steps)
    if not 0 <= branch_step < max_steps:
        raise ValueError(f"--branch-step: must be in [0, {max_steps}) (the scenario's max_steps), got {branch_step}")
    k_T = float(sc.reward.k_T)
    factors = [kt / k_T for kt in k_T_values]

    def keep(ep: Episode) -> bool:
        return ep.outcome == "timeout" or (exits and ep.outcome == "out_of_bounds")

    counts, kept = evaluate(env, policy, episodes, seed, keep, progress)
    timeouts = [ep for ep in kept if ep.outcome == "timeout"]
    iterator = timeouts
    if progress and timeouts:
        from tqdm import tqdm

        iterator = tqdm(timeouts, unit="state", desc="branch", dynamic_ncols=True, file=sys.stderr)
    chaser = pure_pursuit(sc)
    records = [diagnose_state(env, ep, branch_step, policy, min_q, gamma, chaser, factors)
               for ep in iterator]
    report: dict[str, Any] = {
        "meta": {"episodes": episodes, "seed": seed, "seeding": SEEDING, "branch_step": branch_step, "gamma": gamma,
                 "k_T": k_T,
                 "k_T_values": list(k_T_values), "max_steps": max_steps, "scenario": sc.name,
                 "noise": bool(sc.lidar.noise), "detect_walls": bool(sc.lidar.detect_walls),
                 "lidar_range": float(sc.lidar.range), "chase": CHASE_DESCRIPTION,
                 "return": "G = sum_k gamma^k r_k + gamma^K minQ(s_end, pi(s_end)) if the branch ends by timeout "
                           "(truncation), no bootstrap if it terminates; minQ = min of the two online critics",
                 "k_T_rescaling": "terminal term of each step scaled by k_T/k_T(scenario); the critic bootstrap and "
                                  "the policy are those of the checkpoint, unchanged",
                 "replay_checked": "obs, pursuer and evader at the branch step equal the recorded ones bit for bit; "
                                   "the follow branch equals the recorded tail action for action"},
        "outcomes": counts,
        "branches": summarize_branches(records, k_T, k_T_values),
        "states": records,
    }
    if exits:
        w, h = float(sc.arena.width), float(sc.arena.height)
        ex = [exit_record(ep, float(sc.lidar.range), w, h) for ep in kept if ep.outcome == "out_of_bounds"]
        report["exits"] = {"summary": summarize_exits(ex), "records": ex}
    return report


def _fmt(x: Any, spec: str = ".2f") -> str:
    return "n/a" if x is None else format(x, spec)


def _fmt_stats(s: dict, spec: str = ".2f") -> str:
    if not s["n"]:
        return "n/a (none)"
    return f"median {_fmt(s['median'], spec)}  range [{_fmt(s['min'], spec)}, {_fmt(s['max'], spec)}]  (n={s['n']})"


def format_summary(report: dict[str, Any]) -> str:
    m, b, oc = report["meta"], report["branches"], report["outcomes"]
    lines = [f"{m['episodes']} episodes on {m['scenario']} (seed {m['seed']}, noise {m['noise']}): "
             + ", ".join(f"{k} {v}" for k, v in oc.items()),
             f"branch states: {b['states']} timed-out episodes, branched at step {m['branch_step']} "
             f"(gamma {m['gamma']}, k_T {m['k_T']:g}); replays checked bit-exact, chase evader deviation "
             f"{b['chase_evader_max_deviation']:g}"]
    rows = [
        ("chase captures", f"{_fmt(b['chase_capture_fraction'], '.1%')}  outcomes {b['chase_outcomes']}"),
        ("chase steps to capture", _fmt_stats(b["chase_steps_to_capture"], ".0f")),
        ("distance at branch", _fmt_stats(b["distance_at_branch"], ".1f")),
        ("follow distance at T", _fmt_stats(b["follow_distance_at_end"], ".1f")),
        ("follow reward / step", _fmt_stats(b["follow_mean_reward_per_step"], ".3f")),
        ("follow terms / step", "  ".join(f"{k} {v:+.3f}" for k, v in b["follow_mean_terms_per_step"].items())),
        ("G_follow", _fmt_stats(b["G_follow"])),
        ("  of which bootstrap", _fmt_stats(b["follow_bootstrap_part"])),
        ("G_chase", _fmt_stats(b["G_chase"])),
        ("G_chase - G_follow", _fmt_stats(b["G_chase_minus_follow"])),
        ("minQ(s_B, pi)", _fmt_stats(b["q_pi_at_branch"])),
        ("minQ(s_B, chase)", _fmt_stats(b["q_chase_at_branch"])),
        ("minQ pre-capture, chase a", _fmt_stats(b["q_chase_before_capture"])),
        ("minQ pre-capture, pi", _fmt_stats(b["q_pi_before_capture"])),
        ("  pi above chase there", _fmt(b["q_pi_above_chase_before_capture_fraction"], ".1%")),
        ("  pi's action captures too", _fmt(b["pi_captures_before_capture_fraction"], ".1%")),
        ("reward of capture step", _fmt_stats(b["chase_last_reward_at_capture"])),
    ]
    for kt, frac in b["chase_beats_follow_by_k_T"].items():
        rows.append((f"G_chase > G_follow, k_T={kt}", _fmt(frac, ".1%")))
    if "exits" in report:
        e = report["exits"]["summary"]
        rows += [
            ("out-of-bounds exits", str(e["exits"])),
            ("nearest obstacle surface", _fmt_stats(e["nearest_obstacle_surface"], ".1f")),
            (f"  within r_cap={m['lidar_range']:g}", _fmt(e["obstacle_within_lidar_range_fraction"], ".1%")),
            ("  its gap to the wall", _fmt_stats(e["nearest_obstacle_wall_gap"], ".1f")),
            ("last obs: all rays clear", _fmt(e["last_obs_lidar_all_clear_fraction"], ".1%")),
            ("crossing angle (deg)", _fmt_stats(e["crossing_angle_deg"], ".1f")),
            ("speed at exit", _fmt_stats(e["speed"], ".2f")),
            ("evader distance", _fmt_stats(e["evader_distance"], ".1f")),
            ("evader to nearest wall", _fmt_stats(e["evader_wall_distance"], ".1f")),
        ]
    width = max(len(k) for k, _ in rows)
    lines += [f"{k:<{width}}  {v}" for k, v in rows]
    lines.append("(k_T rescaling scales the terminal term only; critic bootstrap and policy unchanged)")
    return "\n".join(lines)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="diagnose_reward.py", description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("checkpoint", metavar="CHECKPOINT", help="training checkpoint.pt (with critics)")
    p.add_argument("--scenario", default=None, help="scenario name or JSON path (default: the map the run trained on)")
    p.add_argument("--noise", action=argparse.BooleanOptionalAction, default=None,
                   help="lidar noise on/off (default: as the scenario says; with no --scenario, as trained)")
    p.add_argument("--episodes", type=int, default=1000, help="test episodes (default 1000)")
    p.add_argument("--seed", type=int, default=12345, help="seed of the first test episode (default 12345)")
    p.add_argument("--branch-step", type=int, default=250, metavar="B", help="branch the timeouts at step B (default 250)")
    p.add_argument("--k-T", type=float, nargs="+", default=list(DEFAULT_K_T), dest="k_T", metavar="K",
                   help="terminal rewards to recompute the chase-vs-follow comparison for (default 10 20 30)")
    p.add_argument("--exits", action="store_true", help="also report the out-of-bounds exits (use --scenario complex)")
    p.add_argument("--out", default=None, metavar="FILE.json",
                   help="result JSON (default results/diagnose-RUN-MAP-sSEED-nEPISODES-DIGEST.json, RUN = the checkpoint's folder, DIGEST a hash of the map, noise and settings)")
    p.add_argument("--threads", type=int, default=1, help="torch threads (default 1)")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    return p


def main(argv: list[str] | None = None) -> int:
    """``python tools/diagnose_reward.py ...``: parse the flags, run ``diagnose_checkpoint``."""
    args = build_parser().parse_args(argv)
    try:
        report, out = diagnose_checkpoint(args.checkpoint, scenario=args.scenario, noise=args.noise,
                                          episodes=args.episodes, seed=args.seed, branch_step=args.branch_step,
                                          k_T_values=args.k_T, exits=args.exits, out=args.out, threads=args.threads,
                                          progress=not args.no_progress)
    except (ValueError, ReplayMismatch) as exc:  # CheckpointError is a ValueError
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(format_summary(report))
    print(f"written {out}", file=sys.stderr)
    return 0


def diagnose_checkpoint(checkpoint, *, scenario: str | None = None, noise: bool | None = None, episodes: int = 1000,
                        seed: int = 12345, branch_step: int = 250, k_T_values: Sequence[float] = DEFAULT_K_T,
                        exits: bool = False, out=None, threads: int = 1, progress: bool = True,
                        extra_meta: dict[str, Any] | None = None) -> tuple[dict[str, Any], Path]:
    """``diagnose`` a training checkpoint (its critics are needed) and write the report JSON
    (default ``results/diagnose-RUN-MAP[-noise]-sSEED-nEPISODES-DIGEST.json``, the digest of the
    settings: ``evaluation.settings_name``); ``(report, path written)``. The env
    is resolved by ``uavsim.app.envs`` as for ``uavsim evaluate``: ``scenario`` defaults to the
    map the run trained on, ``noise`` overrides the map's own only when given."""
    if episodes < 1:
        raise ValueError(f"--episodes: must be >= 1, got {episodes}")
    import torch

    import agents
    from uavsim.app import envs

    torch.set_num_threads(max(1, threads))
    agent, data = agents.load_checkpoint(checkpoint, load_replay=False)
    policy = numpy_actor(agents.load_policy(checkpoint))  # exactly what `uavsim evaluate` runs
    run = data.get("run", {})
    choice = envs.choose_env(env_id=envs.DEFAULT_ENV, scenario=scenario, settings=envs.env_settings(noise=noise),
                             trained=run)
    env = envs.make_env(choice)
    try:
        envs.warn_training_mismatch(run, choice, env)
        report = diagnose(env, policy, critic_min_q(agent), gamma=float(agent.config.gamma), episodes=episodes,
                          seed=seed, branch_step=branch_step, k_T_values=k_T_values, exits=exits, progress=progress)
        report["meta"].update(envs.scenario_meta(env))
    finally:
        env.close()
    report["meta"].update({"checkpoint": str(checkpoint), "algo": data["algo"],
                           "checkpoint_episode": data.get("progress", {}).get("episode"),
                           "scenario_arg": choice.label, **(extra_meta or {})})
    label = f"{choice.stem}{'-noise' if report['meta']['noise'] else ''}"
    if not out:  # a name per setting: a diagnosis of another map, noise or budget never replaces this one
        from uavsim.app.evaluation.results import settings_name

        settings = {"episodes": episodes, "seed": seed, "scenario_hash": report["meta"].get("scenario_hash"),
                    "noise": report["meta"].get("noise"), "branch_step": branch_step,
                    "k_T_values": list(k_T_values), "exits": exits}
        out = settings_name(envs.default_result_path("diagnose", checkpoint, label, seed), settings)
    atomic_write_json(out, report)
    return report, out
