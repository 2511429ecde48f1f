"""One trial: its env, its training run in its own run folder (locked), its evaluations, and the Tune trainable."""
from __future__ import annotations

import contextlib
import json
import os
import shutil
import time
from pathlib import Path
from typing import Any, Callable, Iterable

import gymnasium as gym

from agents.rollout import outcome_of
from agents.metrics import SUCCESS_WINDOW
from uavsim.app.sweep.model import DEFAULT_ENV_ID, SweepError, Trial, trial_settings, agent_config


# --------------------------------------------------------------------------- one trial
def trial_env(t: Trial):
    """The trial's ``(EnvChoice, env)``, built by the one env builder ``uavsim train`` uses."""
    from uavsim.app import envs

    pursuit = t.env_id == DEFAULT_ENV_ID
    choice = envs.choose_env(env_id=t.env_id, scenario=t.scenario if pursuit else None,
                             settings=trial_settings(t) if pursuit else None)
    return choice, envs.make_env(choice)

class EpisodeReporter(gym.Wrapper):
    """Calls ``report(metrics)`` at every episode's end, in the training loop's own thread.

    The trainer writes metrics.csv; this passes the same episode to Tune without a hook in the
    loop (``episode`` counts on from ``start_episode`` after a resume).
    """

    def __init__(self, env: gym.Env, report: Callable[[dict[str, Any]], None], start_episode: int = 0,
                 recent: Iterable[int] = ()) -> None:
        super().__init__(env)
        self._report = report
        self.episode = start_episode
        self._recent = list(recent)[-SUCCESS_WINDOW:]
        self._return = 0.0
        self._steps = 0

    def reset(self, **kwargs):
        self._return, self._steps = 0.0, 0
        return self.env.reset(**kwargs)

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._return += float(reward)
        self._steps += 1
        if terminated or truncated:
            self.episode += 1
            success = bool(info.get("is_success", False))
            self._recent = (self._recent + [int(success)])[-SUCCESS_WINDOW:]
            self._report({"episode": self.episode, "return": self._return, "steps": self._steps,
                          "success": int(success), "success_rate": sum(self._recent) / len(self._recent),
                          "outcome": outcome_of(info, terminated, truncated)})
        return obs, reward, terminated, truncated, info


def run_trial(t: Trial, run_dir: str | os.PathLike, *, episodes: int, checkpoint_every: int = 50,
              evaluate: dict[str, Any] | None = None, sweep_name: str | None = None, tensorboard: bool = True,
              report: Callable[[dict[str, Any]], None] | None = None, threads: int | None = 1) -> dict[str, Any]:
    """Train (or resume) one trial in ``run_dir``, then its evaluations; no Ray needed.

    A run folder with a checkpoint resumes from it (metrics rows newer than the checkpoint are
    dropped by the trainer); one with metrics but no checkpoint yet (killed before the first
    save) starts over. Returns the final metrics (what the summary and Tune see last).
    """
    if threads:
        import torch

        torch.set_num_threads(max(1, int(threads)))
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    with _run_lock(run_dir):
        return _run_trial(t, run_dir, episodes=episodes, checkpoint_every=checkpoint_every, evaluate=evaluate,
                          sweep_name=sweep_name, tensorboard=tensorboard, report=report or (lambda metrics: None))


LOCK_FILE = ".trial.lock"
LOCK_WAIT_S = 300.0
"""How long a trial waits for a run folder that another process still trains: after a driver is
killed, its Ray workers can run on for some seconds; a resumed trial waits for them to end
(the trainer's own lock, ``.train.lock``, refuses at once instead of waiting)."""


@contextlib.contextmanager
def _run_lock(run_dir: Path):
    """An exclusive lock on the run folder for one trial's lifetime (released by the kernel when its
    process dies), so a stale worker and a resumed one never write the same files."""
    try:
        import fcntl
    except ImportError:  # not POSIX: no lock
        yield
        return
    with (run_dir / LOCK_FILE).open("a") as fh:
        deadline = time.monotonic() + LOCK_WAIT_S
        while True:
            try:
                fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except BlockingIOError:
                if time.monotonic() > deadline:
                    raise SweepError(f"{run_dir}: another process has trained this run for {LOCK_WAIT_S:.0f} s "
                                     "more; is the sweep running twice?") from None
                time.sleep(0.5)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def _run_trial(t: Trial, run_dir: Path, *, episodes: int, checkpoint_every: int, evaluate: dict[str, Any] | None,
               sweep_name: str | None, tensorboard: bool, report: Callable[[dict[str, Any]], None]) -> dict[str, Any]:
    import agents

    from uavsim.app import envs

    ckpt = run_dir / "checkpoint.pt"
    if ckpt.exists():  # as uavsim train --resume: the env of the map content it trained on
        agent, data = agents.resume_run(run_dir)
        start, recent = int(data["progress"]["episode"]), data["progress"].get("recent_success", [])
        run = dict(data.get("run", {}))
        env = envs.make_env(envs.choose_env(trained=run))
    else:
        for stale in ("metrics.csv", "config.json", "tb"):
            p = run_dir / stale
            if p.is_dir():
                shutil.rmtree(p)
            elif p.exists():
                p.unlink()
        choice, env = trial_env(t)
        config = agent_config(t, getattr(env.unwrapped, "scenario", None))
        agent = agents.agent_class(t.algo)(env.observation_space, env.action_space, config, seed=t.seed)
        data, start, recent = None, 0, []
        run = {"algo": t.algo, **(envs.run_record(choice, env))}
    run["sweep"] = {"name": sweep_name, "trial": t.name, "arm": t.arm}
    final: dict[str, Any] = {}
    try:
        if start < episodes:
            wrapped = EpisodeReporter(env, report, start_episode=start, recent=recent)
            result = agents.train(wrapped, agent, run_dir, episodes=episodes, seed=t.seed, run=run,
                                  checkpoint_every=checkpoint_every, resume_data=data, show_progress=False,
                                  tensorboard=tensorboard)
            final.update(episode=result.episodes, success_rate=result.success_rate, total_steps=result.total_steps)
    finally:
        env.close()
    for label, path in evaluate_trial(t, run_dir, evaluate).items() if evaluate else ():
        final[f"test_{label}"] = json.loads(Path(path).read_text())["success_rate"]
    return final


def eval_files(run_dir: str | os.PathLike, evaluate: dict[str, Any]) -> dict[str, tuple[str, Path]]:
    """label -> (scenario, ``eval-LABEL-sSEED.json``) for each test of ``evaluate``, named as
    ``uavsim evaluate`` names them (LABEL: the map's name, + "-noise" when the test has noise)."""
    from uavsim.scenario import load_scenario

    out = {}
    for scenario in evaluate["scenarios"]:
        noise = evaluate["noise"] if evaluate.get("noise") is not None else load_scenario(scenario).lidar.noise
        label = f"{Path(scenario).stem}{'-noise' if noise else ''}"
        out[label] = (scenario, Path(run_dir) / f"eval-{label}-s{evaluate['seed']}.json")
    return out


def evaluate_trial(t: Trial, run_dir: str | os.PathLike, evaluate: dict[str, Any],
                   threads: int | None = None) -> dict[str, Path]:
    """Test the final checkpoint's deterministic policy on each scenario of ``evaluate`` with
    ``uavsim evaluate``'s own function; result files already there (a resume) are kept.

    The trial's own env settings (the arm's ``env``: a lidar that sees walls, say) hold in its
    tests too, on each test map: the map is what a test changes, not the agent's world."""
    from uavsim.app.evaluation.checkpoint import evaluate_checkpoint

    out: dict[str, Path] = {}
    ckpt = Path(run_dir) / "checkpoint.pt"
    env_kwargs = dict(t.env) if t.env and t.env_id == DEFAULT_ENV_ID else None
    config = Path(run_dir) / "config.json"
    trained_noise = config.is_file() and bool(json.loads(config.read_text()).get("noise"))
    for label, (scenario, path) in eval_files(run_dir, evaluate).items():
        out[label] = path
        if path.exists() and json.loads(path.read_text()).get("episodes") == int(evaluate["episodes"]):
            continue
        noise = evaluate.get("noise")
        if noise is None and trained_noise:  # the test map's own noise, as the file's label says, not the training's
            noise = label.endswith("-noise")
        evaluate_checkpoint(ckpt, scenario=scenario, episodes=int(evaluate["episodes"]), noise=noise,
                            seed=int(evaluate["seed"]), out=path, threads=threads, workers=1, env_kwargs=env_kwargs,
                            # one process: the trial's own CPU; the checkpoint named relative to the
                            # result file's folder (the run folder), so no machine's folders are recorded
                            extra_meta={"checkpoint": ckpt.name, "sweep_trial": t.name})
    return out


def _tune_trainable(config: dict[str, Any]) -> None:
    """What each Tune trial runs (in a Ray worker): ``run_trial`` reporting to Tune."""
    from ray import tune

    t = Trial.from_dict(config["trial"])
    s = config["sweep"]
    final = run_trial(t, Path(s["dir"]) / t.name, episodes=s["episodes"], checkpoint_every=s["checkpoint_every"],
                      evaluate=s["evaluate"], sweep_name=s["name"], tensorboard=s["tensorboard"],
                      report=tune.report, threads=max(1, int(s["cpus_per_trial"])))
    if final:
        tune.report({**final, "done": True})


def _trial_name(trial) -> str:
    """A Tune trial's name and folder: the sweep trial's own name (``arm-sSEED``)."""
    return trial.config["trial"]["name"]


# Ray saves a sweep's state (tune/tuner.pkl) with these two functions by module path and name, and
# checks the trainable's name when a sweep resumes: their names stay as every saved sweep has them,
# and the runner takes them through these public handles.
TUNE_TRAINABLE = _tune_trainable
"""What each Tune trial runs."""
TRIAL_NAMER = _trial_name
"""Names a Tune trial and its folder."""
