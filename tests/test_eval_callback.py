"""Evaluation during training (agents.evalcb): its own seeded env, the best actor kept, resume."""
import csv

import numpy as np
import pytest
import torch

from agents.checkpoint import load_policy, read_file
from agents.config import make_config
from agents.evalcb import (BEST_FILE, EVAL_HEADER, EVALUATIONS_FILE, PREVIOUS_BEST_FILE, EvalCallback, EvalSpec,
                           read_evaluations, save_actor)
from agents.mptd3 import MPTD3
from agents.numpy_policy import NumpyPolicy
from agents.rollout import run_episode
from agents.training import resume_run, train
from tests.test_agents_training import CONFIG, TinyEnv

pytestmark = pytest.mark.usefixtures("one_torch_thread")


class ScoredEnv(TinyEnv):
    """TinyEnv whose every reward is ``score()`` (to make chosen evaluations the best)."""

    def __init__(self, score):
        super().__init__()
        self.score = score

    def step(self, action):
        obs, _, terminated, truncated, info = super().step(action)
        return obs, float(self.score()), terminated, truncated, info


class Factory:
    """make_env for the evaluation: counts the envs it built, one SIGINT at a chosen eval step."""

    def __init__(self, sigint_at=None, score=None):
        self.built, self.sigint_at, self.score = [], sigint_at, score

    def __call__(self):
        env = TinyEnv(self.sigint_at) if self.score is None else ScoredEnv(self.score)
        self.sigint_at = None
        self.built.append(env)
        return env


def _agent(seed=5):
    env = TinyEnv()
    return MPTD3(env.observation_space, env.action_space, make_config("mptd3", CONFIG), seed=seed)


def _train(out, episodes, evaluation=None, agent=None, data=None, **kw):
    env = TinyEnv(kw.pop("sigint_at", None))
    agent = agent or _agent()
    return agent, train(env, agent, out, episodes=episodes, seed=5, show_progress=False, tensorboard=False,
                        run={"env_id": "Tiny"}, evaluation=evaluation, resume_data=data, **kw)


def _metrics(out):
    with open(out / "metrics.csv", newline="") as f:
        return [r[:-1] for r in csv.reader(f)]  # wall_time aside


def _actor(path):
    return read_file(path)["actor"]


def _same_weights(a, b):
    return a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)


def test_metrics_and_weights_are_the_same_with_and_without_evaluation(tmp_path):
    plain, _ = _train(tmp_path / "plain", 14)
    factory = Factory()
    evaluated, _ = _train(tmp_path / "eval", 14, EvalSpec(every=3, episodes=4, make_env=factory, seed=77))
    assert _metrics(tmp_path / "plain") == _metrics(tmp_path / "eval")
    assert all(torch.equal(p, q) for p, q in zip(plain.actor.parameters(), evaluated.actor.parameters()))
    assert len(factory.built) == 1  # one env of its own, built once
    rows = read_evaluations(tmp_path / "eval" / EVALUATIONS_FILE)
    assert [r.episode for r in rows] == [3, 6, 9, 12] and all(r.episodes == 4 for r in rows)
    with open(tmp_path / "eval" / EVALUATIONS_FILE, newline="") as f:
        assert tuple(next(csv.reader(f))) == EVAL_HEADER
    metrics = {int(r[0]): int(r[2]) for r in _metrics(tmp_path / "eval")[1:]}
    assert [r.total_steps for r in rows] == [metrics[r.episode] for r in rows]


def test_best_flags_follow_the_running_best_and_best_pt_repeats_its_row(tmp_path):
    _train(tmp_path / "run", 20, EvalSpec(every=2, episodes=5, make_env=Factory(), seed=40))
    rows = read_evaluations(tmp_path / "run" / EVALUATIONS_FILE)
    best_so_far = None
    for r in rows:  # a row is "best" iff it beats every earlier one: success rate, then mean return
        score = (r.success_rate, r.mean_return)
        assert r.best == (best_so_far is None or score > best_so_far)
        best_so_far = score if r.best else best_so_far
    best = [r for r in rows if r.best][-1]
    data = read_file(tmp_path / "run" / BEST_FILE)
    assert data["kind"] == "actor" and data["eval"]["episode"] == best.episode and data["run"]["env_id"] == "Tiny"
    policy = NumpyPolicy.from_policy(load_policy(tmp_path / "run" / BEST_FILE))
    env = TinyEnv()
    returns = [run_episode(env, policy, seed=40 + i).episode_return for i in range(5)]  # seed + i, fresh env
    assert np.mean(returns) == best.mean_return and np.std(returns) == best.std_return
    assert not (tmp_path / "run" / PREVIOUS_BEST_FILE).exists()


class Killed(BaseException):
    """A SIGKILL at a checkpoint save: nothing of that save is written."""


def test_a_kill_between_a_new_best_and_its_checkpoint_resumes_as_the_uninterrupted_run(tmp_path, monkeypatch):
    import agents.callbacks

    _train(tmp_path / "plain", 8)
    target = int(_metrics(tmp_path / "plain")[8][2])  # total steps after episode 8

    def spec(agent):  # evaluations score higher the closer training is to episode 8: 2, 4, 6, 8 each a new best
        return EvalSpec(every=2, episodes=3, make_env=Factory(score=lambda: -abs(len(agent.replay) - target)))

    real = agents.callbacks.save_checkpoint

    def save(path, agent, **kw):  # a SIGKILL just before the checkpoint of episode 9 is written
        if kw["progress"]["episode"] == 9:
            raise Killed
        real(path, agent, **kw)

    run = tmp_path / "run"
    agent = _agent()
    _train(run, 6, spec(agent), agent=agent, checkpoint_every=3)
    agent, data = resume_run(run)
    monkeypatch.setattr(agents.callbacks, "save_checkpoint", save)
    with pytest.raises(Killed):
        _train(run, 12, spec(agent), agent=agent, data=data, checkpoint_every=3)
    monkeypatch.setattr(agents.callbacks, "save_checkpoint", real)
    rows = read_evaluations(run / EVALUATIONS_FILE)
    assert [(r.episode, r.best) for r in rows] == [(2, True), (4, True), (6, True), (8, True)]
    assert read_file(run / BEST_FILE)["eval"]["episode"] == 8  # newer than the checkpoint (episode 6)
    assert read_file(run / PREVIOUS_BEST_FILE)["eval"]["episode"] == 6  # the checkpointed best, kept

    agent, data = resume_run(run)
    assert data["progress"]["episode"] == 6
    _train(run, 12, spec(agent), agent=agent, data=data, checkpoint_every=3)
    full = _agent()
    _train(tmp_path / "full", 12, spec(full), agent=full)
    assert read_evaluations(run / EVALUATIONS_FILE) == read_evaluations(tmp_path / "full" / EVALUATIONS_FILE)
    assert _same_weights(_actor(run / BEST_FILE), _actor(tmp_path / "full" / BEST_FILE))
    assert read_file(run / BEST_FILE)["eval"]["episode"] == 8
    assert _metrics(run) == _metrics(tmp_path / "full")
    assert not (run / PREVIOUS_BEST_FILE).exists()


def test_an_evaluation_cut_by_ctrl_c_runs_when_the_run_resumes(tmp_path):
    _train(tmp_path / "full", 8, EvalSpec(every=4, episodes=3, make_env=Factory(), seed=3))
    run = tmp_path / "run"
    factory = Factory(sigint_at=5)  # Ctrl-C in the first evaluation (episode 4)
    agent, result = _train(run, 8, EvalSpec(every=4, episodes=3, make_env=factory, seed=3))
    assert result.interrupted and result.episodes == 4 and read_evaluations(run / EVALUATIONS_FILE) == []
    agent, data = resume_run(run)
    _train(run, 8, EvalSpec(every=4, episodes=3, make_env=Factory(), seed=3), agent=agent, data=data)
    assert read_evaluations(run / EVALUATIONS_FILE) == read_evaluations(tmp_path / "full" / EVALUATIONS_FILE)
    assert _metrics(run) == _metrics(tmp_path / "full")


def _rows_file(folder, rows):
    (folder / EVALUATIONS_FILE).write_text(",".join(EVAL_HEADER) + "\n" + "".join(r.line() for r in rows))


@pytest.mark.parametrize("with_previous", [True, False])
def test_resume_puts_back_the_best_of_the_kept_rows(tmp_path, with_previous):
    from agents.evalcb import EvalRow

    agent = _agent()
    rows = [EvalRow(2, 20, 3, 0.0, 1.0, -5.0, 1.0, 9.0, True), EvalRow(4, 40, 3, 1 / 3, 2 / 3, -4.0, 1.0, 9.0, True),
            EvalRow(6, 60, 3, 0.0, 0.0, -6.0, 1.0, 9.0, False), EvalRow(8, 80, 3, 2 / 3, 1.0, -1.0, 1.0, 9.0, True)]
    _rows_file(tmp_path, rows)
    save_actor(tmp_path / BEST_FILE, agent, run={}, extra={"eval": {"episode": 8}})  # newer than the checkpoint
    if with_previous:
        save_actor(tmp_path / PREVIOUS_BEST_FILE, agent, run={}, extra={"eval": {"episode": 4}})
    cb = EvalCallback(EvalSpec(every=2, episodes=3, make_env=Factory()), agent, tmp_path, run={},
                      first_episode=6, resumed=True)
    assert read_evaluations(tmp_path / EVALUATIONS_FILE) == rows[:3]
    assert not (tmp_path / PREVIOUS_BEST_FILE).exists()
    if with_previous:  # back to the best of episode 4
        assert read_file(tmp_path / BEST_FILE)["eval"]["episode"] == 4 and cb.best_row == rows[1]
    else:  # no best.pt from before the checkpoint: none now, the next evaluation writes one
        assert not (tmp_path / BEST_FILE).exists() and cb.best_row is None


def test_a_new_best_keeps_the_checkpointed_one_until_the_next_checkpoint(tmp_path):
    import dataclasses

    cb = EvalCallback(EvalSpec(every=1, episodes=2, make_env=Factory()), _agent(), tmp_path, run={},
                      first_episode=0, resumed=False)
    first = cb.evaluate(1, 10)
    assert first.best and read_file(tmp_path / BEST_FILE)["eval"]["episode"] == 1
    cb.committed_at(1)  # a checkpoint covers best.pt of episode 1
    cb.rows[-1] = dataclasses.replace(first, success_rate=-1.0)  # so that the same policy beats it now
    second = cb.evaluate(2, 20)
    assert second.best and read_file(tmp_path / BEST_FILE)["eval"]["episode"] == 2
    assert read_file(tmp_path / PREVIOUS_BEST_FILE)["eval"]["episode"] == 1
    third = cb.evaluate(3, 30)  # the same score: not better, best.pt stays
    assert not third.best and read_file(tmp_path / BEST_FILE)["eval"]["episode"] == 2
    cb.committed_at(3)
    assert not (tmp_path / PREVIOUS_BEST_FILE).exists()


def test_spec_rejects_bad_numbers():
    with pytest.raises(ValueError, match="every: must be >= 1"):
        EvalSpec(every=0, episodes=1, make_env=Factory())
    with pytest.raises(ValueError, match="episodes: must be >= 1"):
        EvalSpec(every=1, episodes=0, make_env=Factory())


# -- best.pt is never missing -------------------------------------------------------------
class Kill(BaseException):
    """A SIGKILL at this point: nothing after it runs."""


def _committed_best_then_a_better_one(tmp_path):
    """An EvalCallback whose best.pt (episode 1) is covered by a checkpoint, and a row that makes
    the next evaluation a new best."""
    import dataclasses

    cb = EvalCallback(EvalSpec(every=1, episodes=2, make_env=Factory()), _agent(), tmp_path, run={},
                      first_episode=0, resumed=False)
    first = cb.evaluate(1, 10)
    cb.committed_at(1)
    cb.rows[-1] = dataclasses.replace(first, success_rate=-1.0)  # so that the same policy beats it now
    return cb


@pytest.mark.parametrize("where", ["copying the checkpointed best", "replacing best.pt"])
def test_a_kill_while_a_new_best_is_written_leaves_a_valid_best_pt(tmp_path, monkeypatch, where):
    import os

    import agents.evalcb

    cb = _committed_best_then_a_better_one(tmp_path)
    before = (tmp_path / BEST_FILE).read_bytes()
    real_replace = os.replace

    def killed_replace(src, dst):  # the kill lands just before the rename that commits the file
        if os.path.basename(dst) == (PREVIOUS_BEST_FILE if where.startswith("copying") else BEST_FILE):
            raise Kill
        real_replace(src, dst)

    monkeypatch.setattr(os, "replace", killed_replace)
    with pytest.raises(Kill):
        cb.evaluate(2, 20)
    monkeypatch.setattr(os, "replace", real_replace)
    assert (tmp_path / BEST_FILE).read_bytes() == before  # still there, still the checkpointed best
    assert read_file(tmp_path / BEST_FILE)["eval"]["episode"] == 1 and load_policy(tmp_path / BEST_FILE)
    if where == "replacing best.pt":  # the copy was in place: the same bytes
        assert (tmp_path / PREVIOUS_BEST_FILE).read_bytes() == before
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]  # the writer removed its temp file
    resumed = EvalCallback(EvalSpec(every=1, episodes=2, make_env=Factory()), _agent(), tmp_path, run={},
                           first_episode=1, resumed=True)  # what a resume from the checkpoint makes of it
    assert resumed.best_episode == 1 and read_file(tmp_path / BEST_FILE)["eval"]["episode"] == 1
    assert not (tmp_path / PREVIOUS_BEST_FILE).exists()
    assert agents.evalcb.read_evaluations(tmp_path / EVALUATIONS_FILE)[0].best


def test_a_new_best_past_the_checkpoint_keeps_best_pt_in_place_at_every_step(tmp_path, monkeypatch):
    """At each file operation of writing a new best, best.pt exists and loads (no rename away)."""
    import os

    cb = _committed_best_then_a_better_one(tmp_path)
    seen = []
    real_replace, real_rename = os.replace, os.rename

    def watch(real):
        def op(src, dst):
            seen.append((os.path.basename(dst), (tmp_path / BEST_FILE).exists()))
            real(src, dst)
        return op

    monkeypatch.setattr(os, "replace", watch(real_replace))
    monkeypatch.setattr(os, "rename", watch(real_rename))
    assert cb.evaluate(2, 20).best
    monkeypatch.setattr(os, "replace", real_replace)
    monkeypatch.setattr(os, "rename", real_rename)
    assert [name for name, _ in seen] == [PREVIOUS_BEST_FILE, BEST_FILE, EVALUATIONS_FILE]
    assert all(present for _, present in seen)
    assert read_file(tmp_path / PREVIOUS_BEST_FILE)["eval"]["episode"] == 1
    assert read_file(tmp_path / BEST_FILE)["eval"]["episode"] == 2


# -- tracking rate ------------------------------------------------------------------------
def test_tracking_rate_is_one_minus_collision_and_out_of_bounds_rates_on_the_pursuit_env(tmp_path):
    import collections

    import gymnasium as gym

    import uavsim  # noqa: F401  (registers the env)
    from agents.evalcb import deterministic_policy

    def make():
        return gym.make("uavsim/Pursuit-v0", scenario="simple", max_steps=150)

    env = make()
    # an untrained actor whose 10 test episodes end in all four ways (checked below)
    agent = MPTD3(env.observation_space, env.action_space, make_config("mptd3", {"hidden_sizes": (16, 16)}), seed=2)
    cb = EvalCallback(EvalSpec(every=1, episodes=10, make_env=make, seed=100), agent, tmp_path, run={},
                      first_episode=0, resumed=False)
    row = cb.evaluate(1, 0)
    cb.close()
    policy = deterministic_policy(agent)
    outcomes = collections.Counter(run_episode(env, policy, seed=100 + i).info["outcome"] for i in range(10))
    assert set(outcomes) == {"captured", "collision", "out_of_bounds", "timeout"}
    assert row.success_rate == outcomes["captured"] / 10
    assert row.tracking_rate == pytest.approx(1 - outcomes["collision"] / 10 - outcomes["out_of_bounds"] / 10)
    (written,) = read_evaluations(tmp_path / EVALUATIONS_FILE)
    assert written == row


def test_tracking_rate_counts_successes_and_time_limits_of_any_env():
    from agents.evalcb import tracking_rate
    from agents.rollout import Episode

    eps = [Episode(terminated=True, info={"is_success": True}), Episode(terminated=True, info={}),
           Episode(truncated=True, info={"is_success": False}), Episode(terminated=True, info={"is_success": False})]
    assert tracking_rate(eps) == 0.5  # success and time limit count, the two terminations without success do not


OLD_HEADER = "episode,total_steps,episodes,success_rate,mean_return,std_return,mean_steps,best"


def _old_file(folder):
    """An evaluations.csv as written before the tracking_rate column existed."""
    (folder / EVALUATIONS_FILE).write_text(OLD_HEADER + "\n" + "2,20,3,0.0,-5.0,1.0,9.0,1\n"
                                           "4,40,3,0.6666666666666666,-4.0,1.0,9.0,1\n6,60,3,0.0,-6.0,1.0,9.0,0\n")


def test_an_old_evaluations_csv_reads_with_no_tracking_rate(tmp_path):
    from agents.evalcb import EvalRow

    _old_file(tmp_path)
    assert read_evaluations(tmp_path / EVALUATIONS_FILE) == [
        EvalRow(2, 20, 3, 0.0, None, -5.0, 1.0, 9.0, True), EvalRow(4, 40, 3, 2 / 3, None, -4.0, 1.0, 9.0, True),
        EvalRow(6, 60, 3, 0.0, None, -6.0, 1.0, 9.0, False)]
    (tmp_path / EVALUATIONS_FILE).write_text("episode,total_steps,success_rate\n2,20,0.5\n")
    with pytest.warns(UserWarning, match="header lacks episodes, mean_return, std_return, mean_steps, best"):
        assert read_evaluations(tmp_path / EVALUATIONS_FILE) == []


def test_resuming_a_run_with_an_old_evaluations_csv_migrates_its_header(tmp_path):
    agent = _agent()
    _old_file(tmp_path)
    save_actor(tmp_path / BEST_FILE, agent, run={}, extra={"eval": {"episode": 4}})
    cb = EvalCallback(EvalSpec(every=2, episodes=3, make_env=Factory()), agent, tmp_path, run={},
                      first_episode=6, resumed=True)
    lines = (tmp_path / EVALUATIONS_FILE).read_text().splitlines()
    assert lines[0] == ",".join(EVAL_HEADER) and lines[0].split(",")[3:5] == ["success_rate", "tracking_rate"]
    assert lines[1:] == ["2,20,3,0.0,,-5.0,1.0,9.0,1", "4,40,3,0.6666666666666666,,-4.0,1.0,9.0,1",
                         "6,60,3,0.0,,-6.0,1.0,9.0,0"]  # the old rows, their tracking rate unknown
    assert cb.best_row.episode == 4
    new = cb.evaluate(8, 80)
    rows = read_evaluations(tmp_path / EVALUATIONS_FILE)
    assert [r.episode for r in rows] == [2, 4, 6, 8] and [r.tracking_rate for r in rows[:3]] == [None] * 3
    assert rows[3] == new and 0.0 <= new.tracking_rate <= 1.0
    with open(tmp_path / EVALUATIONS_FILE, newline="") as f:
        assert {len(r) for r in csv.reader(f)} == {len(EVAL_HEADER)}  # one shape of row throughout
    again = EvalCallback(EvalSpec(every=2, episodes=3, make_env=Factory()), agent, tmp_path, run={},
                         first_episode=8, resumed=True)  # a second resume reads back what the first wrote
    assert again.rows == rows


def test_plot_reads_old_new_and_migrated_evaluations(tmp_path):
    pytest.importorskip("matplotlib")
    from uavsim.app.plots.curves import eval_series, plot_curves
    from tests.test_cli_render import write_run

    run = write_run(tmp_path / "run", "mptd3")
    _old_file(run)
    old = eval_series(run)
    assert old.episodes.tolist() == [2, 4, 6] and old.capture.tolist() == pytest.approx([0.0, 200 / 3, 0.0])
    assert old.tracking is None and old.per_evaluation == 3
    plot_curves([run], tmp_path / "old.png")
    cb = EvalCallback(EvalSpec(every=2, episodes=3, make_env=Factory()), _agent(), run, run={},
                      first_episode=6, resumed=True)
    new = cb.evaluate(8, 80)
    mixed = eval_series(run)
    assert mixed.episodes.tolist() == [2, 4, 6, 8]
    assert np.isnan(mixed.tracking[:3]).all() and mixed.tracking[3] == 100.0 * new.tracking_rate
    plot_curves([run], tmp_path / "mixed.png")
    assert (tmp_path / "old.png").stat().st_size > 0 and (tmp_path / "mixed.png").stat().st_size > 0


def test_training_time_evaluation_flies_the_episodes_uavsim_evaluate_flies(tmp_path):
    """The same actor on the same seeds: the callback's test episodes are the batched evaluator's,
    episode for episode (outcome, steps, return bit for bit), and so are its rates."""
    import functools

    import gymnasium as gym

    import uavsim  # noqa: F401  (registers the env)
    from agents.checkpoint import load_checkpoint
    from agents.evalcb import evaluate_agent
    from uavsim.app.evaluation.batched import evaluate_seeds, summarize
    from uavsim.app.evaluation.results import numpy_actor

    checkpoint = "runs/repro/td3-s0/checkpoint.pt"  # committed with the reproduction
    agent, _ = load_checkpoint(checkpoint, load_replay=False)
    make = functools.partial(gym.make, "uavsim/Pursuit-v0", scenario="complex")
    seeds = range(12345, 12357)
    eps = evaluate_agent(agent, make(), len(seeds), seeds[0])
    records = evaluate_seeds(numpy_actor(load_policy(checkpoint)), make, seeds, n_envs=4)
    assert [(e.outcome, e.steps, e.episode_return, e.success) for e in eps] == \
        [(r.outcome, r.steps, r.ret, r.success) for r in records]
    assert len({e.steps for e in eps}) > 1
    cb = EvalCallback(EvalSpec(every=1, episodes=len(seeds), make_env=make, seed=seeds[0]), agent, tmp_path, run={},
                      first_episode=0, resumed=False)
    row = cb.evaluate(1, 0)
    cb.close()
    result = summarize(records, seeds[0])
    assert (row.success_rate, row.tracking_rate, row.mean_steps) == \
        (result.success_rate, result.tracking_rate, result.mean_steps)
    # the means of the same returns: numpy's pairwise mean here, math.fsum there
    assert row.mean_return == pytest.approx(result.mean_return, rel=1e-12, abs=0)
