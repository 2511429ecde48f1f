#!/usr/bin/env python
"""Mutation testing of agents/: does a test fail when the learner is subtly wrong?

Each mutant is one source-text replacement in a file under agents/ (a flipped sign, a wrong
constant, a pool swapped for another). For every mutant this script makes a plain copy of the
repository under the work directory (hard links, the mutated file written fresh, so neither
the shared working tree nor the other copies change), runs the agent tests there with
PYTHONPATH pointing at the copy, and counts the mutant *killed* when any test fails.

    .venv/bin/python tools/mutants.py                 # all mutants, the committed code (HEAD)
    .venv/bin/python tools/mutants.py --tree          # the working tree as it is now
    .venv/bin/python tools/mutants.py --only actor-loss-sign,tau-x10 --tests tests/test_agents_learning.py
    .venv/bin/python tools/mutants.py --list          # the mutants and whether each still applies

The unmutated copy runs first and must pass. A mutant whose original text is no longer in
its file (the code moved on) is reported as "stale" and left out of the total; update its
snippet. Results: a table, ``killed K / total T``, and a JSON file (``--json``).
See docs/MUTATION_TESTING.md.
"""
from __future__ import annotations

import argparse
import io
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import tarfile
import time
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


@dataclass(frozen=True)
class Mutant:
    name: str
    swaps: tuple[tuple[str, str, str], ...]
    """(file, original text, replacement) alternatives, for code that moved between versions:
    the first whose original occurs exactly once in its file is applied."""
    what: str

    def swap(self, base: Path) -> tuple[str, str, str] | None:
        for path, old, new in self.swaps:
            file = base / path
            if file.exists() and file.read_text().count(old) == 1:
                return path, old, new
        return None

    @property
    def path(self) -> str:
        return self.swaps[0][0]


def M(name: str, path: str, old: str, new: str, what: str, *alternatives: tuple[str, str, str]) -> Mutant:
    return Mutant(name, ((path, old, new), *alternatives), what)


TD3, BUF, MP, TRAIN = "agents/td3.py", "agents/buffers.py", "agents/mptd3.py", "agents/training.py"
MUTANTS: tuple[Mutant, ...] = (
    # -- the core six: actor loss, soft update, exploration, timeout storage, pool sizes -----
    M("actor-loss-sign", TD3, "actor_loss = -self.critic.q1(", "actor_loss = self.critic.q1(",
      "actor descends Q_1 instead of ascending it"),
    M("tau-x10", TD3, "self._online, cfg.tau)", "self._online, cfg.tau * 10)", "soft update rate 10 tau"),
    M("exploration-sigma-x5", TD3, "self.rng.normal(0.0, self.config.exploration_noise,",
      "self.rng.normal(0.0, 5 * self.config.exploration_noise,", "exploration noise 5 sigma"),
    M("trainer-done-or-truncated", TRAIN,
      "agent.store(t.obs, t.action, t.reward, t.next_obs, t.terminated, t.truncated)",
      "agent.store(t.obs, t.action, t.reward, t.next_obs, t.terminated or t.truncated, t.truncated)",
      "the trainer stores a timeout as terminal",
      (TRAIN, "agent.store(t.obs, t.action, t.reward, t.next_obs, t.terminated)",
       "agent.store(t.obs, t.action, t.reward, t.next_obs, t.terminated or t.truncated)"),
      (TRAIN, "agent.store(obs, action, reward, next_obs, terminated)",
       "agent.store(obs, action, reward, next_obs, terminated or truncated)")),
    M("pools-beta-0.5", MP, "success_ratio=cfg.success_ratio,", "success_ratio=0.5,",
      "MPTD3 builds its pools with beta 0.5, not the config's"),
    M("temporary-pool-1e6", MP, "temporary_size=cfg.temporary_pool_size,", "temporary_size=1_000_000,",
      "temporary pool sized 1e6, not the config's 200"),
    # -- TD3's update ------------------------------------------------------------------------
    M("no-policy-delay", TD3, "if self.updates % cfg.policy_delay == 0:", "if True:",
      "actor and targets updated at every critic update"),
    M("policy-delay-off-by-one", TD3, "if self.updates % cfg.policy_delay == 0:",
      "if self.updates % cfg.policy_delay == 1 % cfg.policy_delay:", "actor updated at updates 1, 3, 5, ..."),
    M("target-noise-unclipped", TD3, "eps = eps.clamp_(-cfg.target_noise_clip, cfg.target_noise_clip)", "eps = eps",
      "target smoothing noise not clipped to +-c"),
    M("target-noise-sigma-x5", TD3, ".mul_(cfg.target_noise)", ".mul_(5 * cfg.target_noise)",
      "target smoothing noise 5 sigma~"),
    M("target-action-unclamped", TD3, "+ eps).clamp_(-1.0, 1.0)", "+ eps)",
      "smoothed target action not clamped to the action box"),
    M("twin-max", TD3, ".min(dim=0).values", ".max(dim=0).values", "target takes the max of the twin critics"),
    M("twin-q1-only", TD3, "next_action).min(dim=0).values", "next_action)[0]",
      "target reads Q~_1 only (no clipped double Q)"),
    M("gamma-1", TD3, "batch.rewards + cfg.gamma *", "batch.rewards + 1.0 *", "no discount"),
    M("gamma-squared", TD3, "batch.rewards + cfg.gamma *", "batch.rewards + cfg.gamma ** 2 *", "discount gamma^2"),
    M("no-terminal-mask", TD3, "(1.0 - batch.terminated)", "1.0", "bootstraps through terminal transitions"),
    M("inverted-terminal-mask", TD3, "(1.0 - batch.terminated)", "batch.terminated",
      "bootstraps only through terminal transitions (a broken target)"),
    M("target-uses-online-actor", TD3, "(self.actor_target(batch.next_observations)",
      "(self.actor(batch.next_observations)", "target action from the online actor"),
    M("target-uses-online-critic", TD3, "self.critic_target(batch.next_observations, next_action)",
      "self.critic(batch.next_observations, next_action)", "target value from the online critics"),
    M("target-at-current-obs", TD3, "(self.actor_target(batch.next_observations)",
      "(self.actor_target(batch.observations)", "target action at o instead of o'"),
    M("actor-reads-q2", TD3, "self.critic.q1(batch.observations, self.actor(batch.observations))",
      "self.critic(batch.observations, self.actor(batch.observations))[1]", "actor ascends Q_2"),
    M("q1-uses-second-critic", "agents/networks.py", "torch.addmm(b[0], x, w[0])", "torch.addmm(b[1], x, w[1])",
      "TwinCritic.q1 computes critic 2"),
    M("actor-lr-x10", TD3, "_adam(self.actor_params, config.learning_rate)",
      "_adam(self.actor_params, 10 * config.learning_rate)", "actor Adam lr 10x"),
    M("critic-lr-1e-3", TD3, "_adam(self.critic_params, config.learning_rate)", "_adam(self.critic_params, 1e-3)",
      "critic Adam lr 1e-3, not the config's"),
    M("critic-loss-q1-only", TD3, "critic_loss = (q - y).pow(2).mean(dim=1).sum()",
      "critic_loss = (q[0] - y).pow(2).mean()", "only critic 1 regresses on y"),
    M("critic-residual-sign", TD3, "critic_loss = (q - y).pow(2).mean(dim=1).sum()",
      "critic_loss = (q + y).pow(2).mean(dim=1).sum()", "critics regress on -y"),
    M("critic-never-learns", TD3, "self._gradient_step(self.critic_optimizer, critic_loss, self.critic_params)",
      "pass", "no critic gradient step"),
    M("soft-update-1-minus-tau", TD3, "self._online, cfg.tau)", "self._online, 1 - cfg.tau)",
      "target <- (1 - tau) online + tau target"),
    M("soft-update-copies", "agents/networks.py", "torch._foreach_lerp_(targets, online, tau)",
      "torch._foreach_lerp_(targets, online, 1.0)", "polyak_update copies the online weights (hard update)",
      (TD3, "torch._foreach_lerp_(self._targets, self._online, cfg.tau)",
       "torch._foreach_lerp_(self._targets, self._online, 1.0)")),
    M("noise-when-not-exploring", TD3, "if explore and self.config.exploration_noise > 0:",
      "if self.config.exploration_noise > 0:", "act(explore=False) is noisy"),
    M("noise-unclipped", TD3,
      "a = np.clip(a + self.rng.normal(0.0, self.config.exploration_noise, self.act_dim), -1.0, 1.0)",
      "a = a + self.rng.normal(0.0, self.config.exploration_noise, self.act_dim)", "exploratory action leaves the box"),
    M("clip-mode-swapped", TD3, 'if self.config.grad_clip_mode == "norm":', 'if self.config.grad_clip_mode != "norm":',
      "norm and value clipping swapped"),
    M("no-gradient-clipping", TD3, "if clip is None:", "if True:", "g_clip ignored"),
    M("actor-loss-sum", TD3, "self.actor(batch.observations)).float().mean()",
      "self.actor(batch.observations)).float().sum()", "actor loss summed over the batch, not averaged"),
    M("critic-loss-halved", TD3, "critic_loss = (q - y).pow(2).mean(dim=1).sum()",
      "critic_loss = (q - y).pow(2).mean()", "critic loss averaged over both critics (half the sum)"),
    M("adam-beta1-0.5", TD3, "torch.optim.Adam(params, lr=lr, fused=True)",
      "torch.optim.Adam(params, lr=lr, betas=(0.5, 0.999), fused=True)", "Adam's first-moment decay 0.5, not 0.9"),
    M("batch-size-halved", TD3, "batch = self.replay.sample(cfg.batch_size, self.rng)",
      "batch = self.replay.sample(cfg.batch_size // 2, self.rng)", "update samples B/2"),
    # -- timeout_mode (how a timeout is learned from) ------------------------------------------
    M("timeout-mode-ignored", TD3, 'if terminated or not truncated or self.config.timeout_mode == "truncate":',
      "if True:", "timeout_mode terminal/fail behave like truncate"),
    M("timeout-terminal-bootstraps", TD3,
      'if self.config.timeout_mode == "terminal":\n            return reward, True',
      'if self.config.timeout_mode == "terminal":\n            return reward, False',
      'timeout_mode "terminal" stores done = 0'),
    M("timeout-fail-no-penalty", TD3, "return reward - self.config.timeout_penalty, True", "return reward, True",
      'timeout_mode "fail" without the -k_T'),
    M("timeout-penalty-on-terminal", TD3,
      'if terminated or not truncated or self.config.timeout_mode == "truncate":',
      'if not truncated or self.config.timeout_mode == "truncate":',
      "a capture on the last step (terminated and truncated) is penalised as a timeout"),
    # -- MPTD3's pools -----------------------------------------------------------------------
    M("overflow-to-failure", BUF, "self.success_pool.add(*self.temporary_pool.oldest())",
      "self.failure_pool.add(*self.temporary_pool.oldest())", "temporary pool overflow goes to the failure pool",
      (BUF, "self.success_pool.add(tmp.obs[i]", "self.failure_pool.add(tmp.obs[i]")),
    M("overflow-at-199", BUF, "if self.temporary_pool.full:",
      "if len(self.temporary_pool) >= self.temporary_pool.capacity - 1:", "overflow one transition early",
      (BUF, "if tmp.size == tmp.capacity:", "if tmp.size >= tmp.capacity - 1:")),
    M("timeout-to-success", BUF, "to_success = success or (timeout and self.timeout_to_success)",
      "to_success = success or timeout", "a timeout always counts as success"),
    M("success-to-failure", BUF, "to_success = success or (timeout and self.timeout_to_success)",
      "to_success = timeout and self.timeout_to_success", "captures go to the failure pool"),
    M("timeout-pool-ignored", MP, 'timeout_to_success=cfg.timeout_pool == "success",', "timeout_to_success=False,",
      "config.timeout_pool ignored"),
    M("eq22-no-fallback", BUF, "b1 = min(n_success, batch_size - n_failure)",
      "b1 = min(n_success, round(success_ratio * batch_size))",
      "Eq. 22: a short failure pool is not topped up from the success pool"),
    M("eq22-beta-floor", BUF, "b1 = min(n_success, round(success_ratio * batch_size))",
      "b1 = min(n_success, int(success_ratio * batch_size) - 1)", "b1 one short of round(beta B)"),
    M("pools-with-replacement", BUF, "rng.choice(len(self.success_pool), size=b1, replace=False)",
      "rng.choice(len(self.success_pool), size=b1, replace=True)", "success pool sampled with replacement"),
    # -- the trainer and resume --------------------------------------------------------------
    M("success-by-default", "agents/rollout.py", 'return bool(self.info.get("is_success", False))',
      'return bool(self.info.get("is_success", True))', "an episode without is_success counts as a success",
      (TRAIN, 'success = bool(info.get("is_success", False))', 'success = bool(info.get("is_success", True))')),
    M("no-warm-up", TRAIN, "agent.random_action() if state.total_steps < cfg.learning_starts",
      "agent.random_action() if state.total_steps < 0", "no random warm-up actions",
      (TRAIN, "agent.random_action() if total_steps < cfg.learning_starts",
       "agent.random_action() if total_steps < 0")),
    M("updates-during-warm-up", TRAIN, "if state.total_steps > cfg.learning_starts and agent.can_update():",
      "if agent.can_update():", "gradient steps during the warm-up",
      (TRAIN, "if total_steps > cfg.learning_starts and agent.can_update():", "if agent.can_update():")),
    M("warm-up-one-step-longer", TRAIN, "agent.random_action() if state.total_steps < cfg.learning_starts",
      "agent.random_action() if state.total_steps <= cfg.learning_starts", "learning_starts + 1 random actions"),
    M("updates-one-step-early", TRAIN, "if state.total_steps > cfg.learning_starts and agent.can_update():",
      "if state.total_steps >= cfg.learning_starts and agent.can_update():", "first update one step early"),
    M("gradient-steps-ignored", TRAIN, "for _ in range(cfg.gradient_steps):", "for _ in range(1):",
      "one update per env step whatever config.gradient_steps says"),
    M("resume-drops-torch-rng", TD3, 'self.torch_rng.set_state(state["torch_rng"])', "pass",
      "resume forgets the target-noise RNG"),
    M("resume-drops-env-rng", TRAIN, 'set_env_rng_state(env, resume_data.get("env_rng"))', "pass",
      "resume forgets the env's RNG"),
)

FIRST = ("tests/test_agents_mutants.py", "tests/test_agents_paper.py")
"""Run first: they kill most mutants in seconds (pytest -x stops at the first failure)."""
LAST = ("tests/test_agents_learning.py",)
"""Run last: the learning test trains for seconds."""


def export_head(dest: Path) -> None:
    data = subprocess.run(["git", "-C", str(REPO), "archive", "HEAD"], check=True, capture_output=True).stdout
    with tarfile.open(fileobj=io.BytesIO(data)) as tar:
        tar.extractall(dest, filter="data")


def export_tree(dest: Path) -> None:
    """Tracked and untracked-but-not-ignored files as they are now (deleted ones skipped)."""
    names = subprocess.run(["git", "-C", str(REPO), "ls-files", "-co", "--exclude-standard", "-z"], check=True,
                           capture_output=True).stdout.decode().split("\0")
    for name in filter(None, names):
        src = REPO / name
        if src.is_file():
            (dest / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / name)


def make_copy(base: Path, dest: Path, m: Mutant | None) -> None:
    shutil.copytree(base, dest, copy_function=os.link)
    if m is not None:
        path, old, new = m.swap(base)
        target = dest / path
        text = target.read_text().replace(old, new)
        target.unlink()  # break the hard link: base keeps the original
        target.write_text(text)


PRELOAD = ("numpy", "torch", "gymnasium", "pymunk", "jsonschema", "pytest")
"""Imported once by the parent before it forks a child per test run (``--fork``, the default):
nothing from the repository, only the heavy third-party modules every run would import."""


def _child(copy: Path, tests: list[str], log: Path) -> None:
    """In a forked child: run pytest on ``tests`` in ``copy``, output to ``log``; never returns."""
    try:
        fd = os.open(log, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        os.dup2(fd, 1)
        os.dup2(fd, 2)
        os.chdir(copy)
        sys.path.insert(0, str(copy))
        os.environ["PYTHONPATH"] = str(copy)
        sys.dont_write_bytecode = True
        import pytest

        rc = int(pytest.main(["-x", "-q", "-p", "no:cacheprovider", *tests]))
        agents = sys.modules.get("agents")
        if agents is not None and not str(getattr(agents, "__file__", "")).startswith(str(copy)):
            print(f"agents was imported from {agents.__file__}, not from the copy {copy}")
            rc = 98
        sys.stdout.flush()
        sys.stderr.flush()
    except BaseException:  # noqa: BLE001  (report anything, then leave without cleanup)
        import traceback

        traceback.print_exc()
        rc = 99
    os._exit(rc)


class Runner:
    """Runs pytest in a copy, ``jobs`` at a time: forked from this preloaded process, or as
    plain subprocesses (``--no-fork``). The parent stays single-threaded so forking is safe."""

    def __init__(self, fork: bool) -> None:
        self.fork = fork
        if fork:
            import importlib

            for name in PRELOAD:
                importlib.import_module(name)

    def launch(self, copy: Path, tests: list[str], log: Path):
        if self.fork:
            sys.stdout.flush()
            sys.stderr.flush()
            pid = os.fork()
            if pid == 0:
                _child(copy, tests, log)
            return pid
        env = {**os.environ, "PYTHONPATH": str(copy), "PYTHONDONTWRITEBYTECODE": "1"}
        out = open(log, "w")
        proc = subprocess.Popen([sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", *tests],
                                cwd=copy, env=env, stdout=out, stderr=subprocess.STDOUT)
        out.close()
        return proc

    def poll(self, handle) -> int | None:
        if self.fork:
            pid, status = os.waitpid(handle, os.WNOHANG)
            return None if pid == 0 else os.waitstatus_to_exitcode(status)
        return handle.poll()

    def kill(self, handle) -> None:
        if self.fork:
            os.kill(handle, signal.SIGKILL)
            os.waitpid(handle, 0)
        else:
            handle.kill()
            handle.wait()


def first_failure(log: Path, rc: int) -> str:
    failed = re.findall(r"^(?:FAILED|ERROR) (\S+)", log.read_text(errors="replace"), re.M)
    return failed[0] if failed else f"pytest exit {rc}"


@dataclass
class Job:
    key: str
    copy: Path
    stages: list[list[str]]
    stage: int = 0
    handle: object = None
    started: float = 0.0
    begun: float = 0.0
    status: str = ""
    by: str = ""
    seconds: float = 0.0


def run_all(runner: Runner, jobs: list[Job], parallel: int, timeout: float, on_done) -> None:
    """Each job runs its stages in order until one fails (killed) or all pass (survived)."""
    pending, running = list(jobs), []
    while pending or running:
        while pending and len(running) < parallel:
            job = pending.pop(0)
            job.begun = job.begun or time.perf_counter()
            job.started = time.perf_counter()
            job.handle = runner.launch(job.copy, job.stages[job.stage], job.copy / f".stage{job.stage}.log")
            running.append(job)
        time.sleep(0.05)
        for job in list(running):
            rc = runner.poll(job.handle)
            if rc is None and time.perf_counter() - job.begun > timeout:
                runner.kill(job.handle)
                job.status, job.by = "timeout", f"still running after {timeout:.0f} s (stage {job.stage + 1})"
            elif rc is None:
                continue
            elif rc != 0:
                job.status, job.by = "killed", first_failure(job.copy / f".stage{job.stage}.log", rc)
            elif job.stage + 1 < len(job.stages):
                job.stage += 1
                running.remove(job)
                pending.insert(0, job)
                continue
            else:
                job.status = "survived"
            job.seconds = time.perf_counter() - job.begun
            running.remove(job)
            on_done(job)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tree", action="store_true", help="mutate the working tree as it is (default: HEAD)")
    ap.add_argument("--only", help="comma-separated mutant names")
    ap.add_argument("--tests", nargs="*", help="test files (default: tests/test_agents_*.py)")
    ap.add_argument("--jobs", type=int, default=max(1, min(4, (os.cpu_count() or 2))))
    ap.add_argument("--timeout", type=float, default=None,
                    help="seconds per mutant (default: 4 x the unmutated run, at least 120); a mutant that runs "
                         "out of time is reported as 'timeout', neither killed nor survived")
    ap.add_argument("--overlay", nargs="*", default=[],
                    help="working-tree files copied over the exported code (e.g. tests not yet committed)")
    ap.add_argument("--workdir", default="/tmp/mutants")
    ap.add_argument("--json", help="write the results here")
    ap.add_argument("--no-fork", dest="fork", action="store_false",
                    help="start every test run as a fresh interpreter (slower: no preloaded torch)")
    ap.add_argument("--list", action="store_true", help="list the mutants and whether each applies, then exit")
    args = ap.parse_args(argv)

    mutants = list(MUTANTS)
    if args.only:
        wanted = args.only.split(",")
        unknown = sorted(set(wanted) - {m.name for m in mutants})
        if unknown:
            ap.error(f"unknown mutant(s): {', '.join(unknown)}")
        mutants = [m for m in mutants if m.name in wanted]

    work = Path(args.workdir)
    if work.exists():
        shutil.rmtree(work)
    base = work / "base"
    base.mkdir(parents=True)
    (export_tree if args.tree else export_head)(base)
    for name in args.overlay:
        (base / name).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(REPO / name, base / name)
    source = "working tree" if args.tree else "HEAD " + subprocess.run(
        ["git", "-C", str(REPO), "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip()
    if args.overlay:
        source += " + working-tree " + " ".join(args.overlay)

    stale = [m for m in mutants if m.swap(base) is None]
    live = [m for m in mutants if m.swap(base) is not None]
    if args.list:
        for m in mutants:
            swap = m.swap(base)
            print(f"{m.name:28s} {swap[0] if swap else m.path:20s} {'ok' if swap else 'STALE'}  {m.what}")
        return 0

    found = sorted(str(p.relative_to(base)) for p in (base / "tests").glob("test_agents_*.py"))
    if args.tests:
        stages = [args.tests]
    else:  # the fast hand-arithmetic files first, alone: most mutants die there
        first = [t for t in FIRST if t in found]
        stages = [first, [t for t in found if t not in FIRST + LAST] + [t for t in LAST if t in found]]
        stages = [stage for stage in stages if stage]
    tests = [t for stage in stages for t in stage]
    print(f"source: {source}; tests: {' '.join(tests)}; {len(live)} mutants, {args.jobs} jobs", flush=True)

    runner = Runner(fork=args.fork)
    clean = Job("unmutated", work / "clean", stages)
    make_copy(base, clean.copy, None)
    run_all(runner, [clean], 1, args.timeout or 3600.0, lambda job: None)
    if clean.status != "survived":
        print(f"the unmutated code fails its tests ({clean.by}); fix that first", file=sys.stderr)
        return 2
    timeout = args.timeout or max(120.0, 4 * clean.seconds)
    print(f"unmutated: all tests pass ({clean.seconds:.1f} s); limit per mutant {timeout:.0f} s", flush=True)

    jobs = []
    for i, m in enumerate(live, 1):
        job = Job(m.name, work / f"{i:02d}-{m.name}", stages)
        make_copy(base, job.copy, m)
        jobs.append(job)

    def done(job: Job) -> None:
        print(f"  {job.key:28s} {job.status:8s} {job.seconds:5.1f} s  {job.by}", flush=True)
        shutil.rmtree(job.copy, ignore_errors=True)

    t0 = time.perf_counter()
    run_all(runner, jobs, args.jobs, timeout, done)
    results = [{"name": m.name, "path": m.swap(base)[0], "what": m.what, "status": j.status, "by": j.by,
                "seconds": round(j.seconds, 1)} for m, j in zip(live, jobs)]
    killed = sum(r["status"] == "killed" for r in results)
    print(f"\n{'mutant':28s} {'file':20s} {'status':8s} killed by")
    for r in results:
        print(f"{r['name']:28s} {r['path']:20s} {r['status']:8s} {r['by']}")
    for m in stale:
        print(f"{m.name:28s} {m.path:20s} STALE    no original text of it is (exactly once) in its file")
    timeouts = sum(r["status"] == "timeout" for r in results)
    print(f"\nkilled {killed} / total {len(results)}" + (f" ({timeouts} timed out)" if timeouts else "")
          + f"  ({time.perf_counter() - t0:.0f} s, {source})")
    if args.json:
        from agents.fileio import atomic_write_text  # only now: the children import the copies' agents

        atomic_write_text(args.json, json.dumps({"source": source, "tests": tests, "killed": killed,
                                                 "total": len(results), "timeouts": timeouts, "stale": [m.name for m in stale],
                                                 "results": results}, indent=2) + "\n")
    shutil.rmtree(work, ignore_errors=True)
    return 0 if killed == len(results) else 1


if __name__ == "__main__":
    sys.exit(main())
