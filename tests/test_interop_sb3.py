"""A Stable-Baselines3 model zip (TD3, SAC, PPO, and A2C/DDPG) trained on uavsim/Pursuit-v0 flies in
``uavsim evaluate`` / ``record`` (and ``watch``, through the same ``record_cmd.flight``), with
exactly the actions of a hand-written ``model.predict(obs, deterministic=True)`` loop, although
the zip is read as data (its actor rebuilt in plain torch, nothing unpickled, SB3 not imported).
Hostile zips (pickled payloads, zip bombs): tests/test_untrusted_files.py."""
from __future__ import annotations

import io
import json
import pickle
import re
import subprocess
import sys
import zipfile

import gymnasium as gym
import numpy as np
import pytest

import uavsim
from uavsim.app.zoo import catalog as models
from uavsim.scenario import SCENARIO_DIR
from uavsim.app.zoo import sb3 as sb3_interop
from uavsim.app.cli import main
from test_watch import uavsim as watch_cli

sb3 = pytest.importorskip("stable_baselines3")



def tiny(**more):
    """Small nets, CPU; a fresh dict each time (SB3 adds keys to policy_kwargs)."""
    return {"policy_kwargs": {"net_arch": [16, 16]}, "seed": 0, "device": "cpu", "verbose": 0, **more}


@pytest.fixture(scope="module")
def zips(tmp_path_factory):
    """One tiny model of each algorithm, trained a few hundred steps on the default map (about 2 s)."""
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # tiny nets: more threads only contend (20x slower on a busy 2-core box)
    d = tmp_path_factory.mktemp("sb3")
    env = gym.make(uavsim.ENV_ID)
    made = {}
    off_policy = {"learning_starts": 100, "batch_size": 32, "buffer_size": 1000}
    for name, kwargs, steps in (("TD3", off_policy, 150), ("SAC", off_policy, 150),
                                ("PPO", {"n_steps": 64, "batch_size": 32, "n_epochs": 1}, 64)):
        model = getattr(sb3, name)("MlpPolicy", env, **tiny(**kwargs)).learn(steps)
        made[name] = d / f"{name.lower()}-pursuit.zip"
        model.save(made[name])
    env.close()
    torch.set_num_threads(threads)
    return made


def by_hand(path, cls, episodes: int, seed: int, **make):
    """The reference: SB3's own predict, one observation at a time, episode i reset with seed + i."""
    model = getattr(sb3, cls).load(path, device="cpu")
    env = gym.make(uavsim.ENV_ID, **make)
    out = []
    for i in range(episodes):
        obs, info = env.reset(seed=seed + i)
        total, steps, done = 0.0, 0, False
        while not done:
            action, _ = model.predict(obs, deterministic=True)
            obs, reward, terminated, truncated, info = env.step(action)
            total += float(reward)
            steps += 1
            done = terminated or truncated
        out.append((info["outcome"], steps, total))
    env.close()
    return out


@pytest.mark.parametrize("cls", ["TD3", "SAC", "PPO"])
def test_evaluate_an_sb3_zip_equals_its_own_predict(zips, cls, tmp_path, capsys):
    out = tmp_path / "r.json"
    assert main(["evaluate", str(zips[cls]), "--episodes", "3", "--seed", "7", "--env-kwargs", "max_steps=60",
                 "--out", str(out), "--workers", "2"]) == 0
    result = json.loads(out.read_text())
    expected = by_hand(zips[cls], cls, 3, 7, max_steps=60)
    assert result["meta"]["algo"] == f"sb3-{cls.lower()}"
    assert result["meta"]["checkpoint"] == str(zips[cls])
    assert result["mean_steps"] == pytest.approx(sum(s for _, s, _ in expected) / 3)
    assert result["mean_return"] == pytest.approx(sum(r for _, _, r in expected) / 3, rel=1e-12, abs=1e-12)
    for outcome in {o for o, _, _ in expected}:
        assert result["outcomes"][outcome] == sum(o == outcome for o, _, _ in expected)
    assert f"sb3-{cls.lower()} on simple, 3 episodes" in capsys.readouterr().out


def test_sequential_and_batched_evaluation_of_a_zip_agree(zips, tmp_path):
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    common = ["--episodes", "4", "--env-kwargs", "max_steps=40"]
    assert main(["evaluate", str(zips["SAC"]), *common, "--out", str(a)]) == 0
    assert main(["evaluate", str(zips["SAC"]), *common, "--out", str(b), "--sequential"]) == 0
    ra, rb = json.loads(a.read_text()), json.loads(b.read_text())
    for key in ("outcomes", "mean_steps", "mean_return", "mean_path_length"):
        assert ra[key] == rb[key], key


def test_record_an_sb3_zip(zips, tmp_path, capsys):
    gif = tmp_path / "f.gif"
    assert main(["record", str(zips["TD3"]), "--out", str(gif), "--max-steps", "30", "--size", "120",
                 "--seed", "3"]) == 0
    printed = capsys.readouterr().out
    [(outcome, steps, total)] = by_hand(zips["TD3"], "TD3", 1, 3, max_steps=30)
    assert f"episode 1: {outcome} after {steps} steps, return {total:.2f}" in printed
    from PIL import Image

    with Image.open(gif) as im:
        assert im.n_frames == steps + 1  # the reset frame and one per step (the last one held)


def rezip(src, dst, *, data=None, state=None, drop=()):
    """A copy of the SB3 zip ``src`` with its ``data`` JSON (a function of the dict) and/or its
    ``policy.pth`` state dict (likewise) changed."""
    import torch

    with zipfile.ZipFile(src) as z:
        entries = {n: z.read(n) for n in z.namelist() if n not in drop}
    if data is not None:
        entries["data"] = json.dumps(data(json.loads(entries["data"]))).encode()
    if state is not None:
        buffer = io.BytesIO()
        torch.save(state(torch.load(io.BytesIO(entries["policy.pth"]), weights_only=True)), buffer)
        entries["policy.pth"] = buffer.getvalue()
    with zipfile.ZipFile(dst, "w") as z:
        for name, raw in entries.items():
            z.writestr(name, raw)
    return dst


def observations(n=64, spread=3.0):
    """Observations beyond the env's bounds too, so that PPO's clipping and the tanh saturate."""
    return np.random.default_rng(1).uniform(-spread, spread, (n, 20)).astype(np.float32)


def predicted(path, cls, obs):
    model = getattr(sb3, cls).load(path, device="cpu")
    return np.stack([model.predict(row, deterministic=True)[0] for row in obs])


@pytest.mark.parametrize("cls", ["TD3", "SAC", "PPO"])
def test_the_torch_actor_gives_predicts_actions(zips, cls):
    """The rebuilt actor against SB3's own predict on trained models, one row and a batch."""
    obs = observations()
    expected = predicted(zips[cls], cls, obs)
    policy = sb3_interop.load(zips[cls])
    np.testing.assert_allclose(policy(obs), expected, rtol=0, atol=1e-6)
    np.testing.assert_allclose(policy(obs[3]), expected[3], rtol=0, atol=1e-6)
    assert policy(obs).dtype == expected.dtype


def test_ppos_mean_is_clipped_to_the_action_box(zips, tmp_path):
    """SB3 starts action_net with gain 0.01 (actions near 0): scaled up, the mean leaves the Box."""
    big = rezip(zips["PPO"], tmp_path / "big.zip", state=lambda s: {**s, "action_net.weight": s["action_net.weight"] * 300})
    obs = observations()
    expected = predicted(big, "PPO", obs)
    assert (np.abs(expected) == 1).any() and (np.abs(expected) < 1).any()
    np.testing.assert_allclose(sb3_interop.load(big)(obs), expected, rtol=0, atol=1e-6)


LAYOUTS = [  # (algorithm, kwargs): the other policy layouts a user may have trained
    ("A2C", {"policy_kwargs": {"net_arch": [12]}}),
    ("DDPG", {"buffer_size": 10, "policy_kwargs": {"net_arch": [8, 8]}}),
    ("TD3", {"buffer_size": 10, "policy_kwargs": {"net_arch": [], "activation_fn": "Tanh"}}),
    ("SAC", {"buffer_size": 10, "policy_kwargs": {"net_arch": [12], "activation_fn": "ELU"}}),
    ("PPO", {"use_sde": True, "policy_kwargs": {"net_arch": {"pi": [8, 6], "vf": [12]}, "activation_fn": "ReLU"}}),
]


@pytest.mark.parametrize("cls, kwargs", LAYOUTS, ids=[f"{c}-{i}" for i, (c, _) in enumerate(LAYOUTS)])
def test_other_layouts_and_activations_give_predicts_actions(cls, kwargs, tmp_path):
    import torch

    kwargs = json.loads(json.dumps(kwargs))
    if "activation_fn" in kwargs["policy_kwargs"]:
        kwargs["policy_kwargs"]["activation_fn"] = getattr(torch.nn, kwargs["policy_kwargs"]["activation_fn"])
    env = gym.make(uavsim.ENV_ID)
    model = getattr(sb3, cls)("MlpPolicy", env, seed=0, device="cpu", verbose=0, **kwargs)
    env.close()
    path = tmp_path / f"{cls}.zip"
    model.save(path)
    obs = observations()
    policy = sb3_interop.load(path)
    assert policy.algo == f"sb3-{cls.lower()}"
    np.testing.assert_allclose(policy(obs), predicted(path, cls, obs), rtol=0, atol=1e-6)


def test_a_batch_is_predicted_row_by_row(zips):
    policy = models.load_policy(zips["PPO"])
    model = sb3.PPO.load(zips["PPO"], device="cpu")
    obs = np.random.default_rng(0).uniform(-1, 1, (5, 20)).astype(np.float32)
    batch = policy(obs)
    assert batch.shape == (5, 2)
    for row, action in zip(obs, batch):
        np.testing.assert_array_equal(action, model.predict(row, deterministic=True)[0])
    assert not policy.fork_safe


def test_the_algorithm_is_read_from_the_zip(zips):
    for cls, path in zips.items():
        assert sb3_interop.is_sb3_zip(path)
        assert sb3_interop.guess_algorithm(sb3_interop.read_data(path)) == cls
        assert models.load_policy(path).algo == f"sb3-{cls.lower()}"
    assert not sb3_interop.is_sb3_zip(models.SHIPPED_MODELS / "mptd3-simple" / "actor.pt")


def test_the_spaces_come_from_the_plain_json_fields(zips):
    env = gym.make(uavsim.ENV_ID)
    policy = sb3_interop.load(zips["SAC"])
    assert policy.observation_space == env.observation_space  # shape, dtype, every bound (0.70710677 too)
    assert policy.action_space == env.action_space
    env.close()


def test_a_model_of_another_lidar_is_refused_naming_the_file(tmp_path, capsys):
    five = tmp_path / "r5.json"
    sc = json.loads((SCENARIO_DIR / "simple.json").read_text())
    sc.pop("$schema", None)
    sc["lidar"] = {**sc.get("lidar", {}), "n_rays": 5}
    five.write_text(json.dumps(sc))
    env = gym.make(uavsim.ENV_ID, scenario=str(five))
    path = tmp_path / "td3-five.zip"
    sb3.TD3("MlpPolicy", env, **tiny(buffer_size=10)).save(path)
    env.close()
    assert main(["evaluate", str(path), "--episodes", "1", "--out", str(tmp_path / "r.json")]) == 2
    err = capsys.readouterr().err
    assert str(path) in err and "observations" in err and "16" in err and "20" in err


def test_action_bounds_must_match(zips):
    policy = models.load_policy(zips["TD3"])
    env = gym.make(uavsim.ENV_ID)
    models.check_spaces(zips["TD3"], policy, env)  # fits
    policy.action_space = gym.spaces.Box(-2.0, 2.0, (2,), np.float32)
    with pytest.raises(ValueError, match=r"td3-pursuit.zip: the Stable-Baselines3 model's actions are scaled to"):
        models.check_spaces(zips["TD3"], policy, env)
    env.close()


def test_without_sb3_installed_a_zip_still_flies(zips, monkeypatch):
    obs = observations(8)
    expected = predicted(zips["TD3"], "TD3", obs)
    monkeypatch.setitem(sys.modules, "stable_baselines3", None)  # "import stable_baselines3" fails
    np.testing.assert_allclose(models.load_policy(zips["TD3"])(obs), expected, rtol=0, atol=1e-6)


def test_reading_a_zip_imports_no_sb3(zips):
    code = ("import sys, numpy as np; from uavsim.app.zoo import catalog as models; "
            f"p = models.load_policy({str(zips['SAC'])!r}); print(p(np.zeros(20, np.float32)).shape, "
            "'stable_baselines3' in sys.modules)")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    assert res.stdout.split() == ["(2,)", "False"]


def _class_ref(cls) -> dict:
    import base64

    return {":type:": "<class 'abc.ABCMeta'>", ":serialized:": base64.b64encode(pickle.dumps(cls)).decode()}


def refusals():
    from stable_baselines3.td3.policies import CnnPolicy

    def pop_plain(key):
        def change(d):
            d[key] = {k: v for k, v in d[key].items() if k in (":type:", ":serialized:")}
            return d
        return change

    return [  # (name, data change, state change, message fragment)
        ("cnn-policy", lambda d: {**d, "policy_class": _class_ref(CnnPolicy)}, None,
         "policy class (stable_baselines3.td3.policies.CnnPolicy) is none of the MlpPolicy actors"),
        ("dict-observations", lambda d: {**d, "observation_space": {
            **d["observation_space"], ":type:": "<class 'gymnasium.spaces.dict.Dict'>"}}, None,
         "data: observation_space is a Dict space; uavsim flies models of Box observations"),
        ("discrete-actions", lambda d: {**d, "action_space": {
            ":type:": "<class 'gymnasium.spaces.discrete.Discrete'>", "n": 5}}, None,
         "data: action_space is a Discrete space"),
        ("spaces-only-pickled", pop_plain("observation_space"), None,
         "data: observation_space is stored only as a pickle (an older Stable-Baselines3 wrote it); "
         "this reader never unpickles: load the model with stable_baselines3"),
        ("unknown-activation", lambda d: {**d, "policy_kwargs": {
            **d["policy_kwargs"], "activation_fn": "<class 'mypackage.Swish'>"}}, None,
         "data: policy_kwargs.activation_fn \"<class 'mypackage.Swish'>\" is not a torch.nn activation"),
        ("custom-extractor", lambda d: {**d, "policy_kwargs": {
            **d["policy_kwargs"], "features_extractor_class": "<class 'mypackage.Extractor'>"}}, None,
         "policy_kwargs.features_extractor_class is <class 'mypackage.Extractor'>, not SB3's FlattenExtractor"),
        ("extractor-weights", None, lambda s: {**s, "actor.features_extractor.linear.weight": s["actor.mu.0.weight"]},
         "policy.pth holds weights a TD3 MlpPolicy has not (actor.features_extractor.linear.weight)"),
        ("gap-in-layers", None, lambda s: {k.replace("actor.mu.2.", "actor.mu.3."): v for k, v in s.items()},
         "policy.pth: actor.mu is not an MLP of Linear layers with activations between them (layers at [0, 3, 4])"),
        ("wrong-input-size", lambda d: {**d, "observation_space": {
            **d["observation_space"], "_shape": [19], "low": "[" + " 0." * 19 + "]", "high": "[" + " 1." * 19 + "]"}},
         None, "policy.pth: the actor maps 20 inputs to 2 outputs, its data says observations (19,)"),
        ("nan-weights", None, lambda s: {**s, "actor.mu.0.bias": s["actor.mu.0.bias"] * float("nan")},
         "policy.pth: actor weights 'actor.mu.0' hold NaN or inf"),
        ("no-policy-pth", None, None, "is no Stable-Baselines3 save: it has no 'policy.pth' entry"),
    ]


REFUSALS = refusals()


@pytest.mark.parametrize("name, data, state, fragment", REFUSALS, ids=[r[0] for r in REFUSALS])
def test_a_zip_this_reader_cannot_rebuild_is_refused_with_why_and_what_to_do(zips, tmp_path, capsys, name, data,
                                                                             state, fragment):
    bad = rezip(zips["TD3"], tmp_path / f"{name}.zip", data=data, state=state,
                drop=("policy.pth",) if name == "no-policy-pth" else ())
    if name == "no-policy-pth":
        with zipfile.ZipFile(bad, "a") as z:
            z.writestr("sub/policy.pth", b"")  # still recognised as an SB3 zip, as SB3 would not read it
    with pytest.raises(sb3_interop.Sb3ZipError) as err:
        sb3_interop.load(bad)
    assert str(err.value).startswith(f"{bad}: ")
    assert fragment in str(err.value)
    if name not in ("nan-weights", "wrong-input-size", "no-policy-pth", "spaces-only-pickled"):
        assert "in a Python process you trust" in str(err.value)
    assert main(["evaluate", str(bad), "--episodes", "1", "--out", str(tmp_path / "r.json")]) == 2
    printed = capsys.readouterr().err
    assert fragment in printed and "Traceback" not in printed


def test_a_broken_zip_names_the_file(tmp_path, capsys):
    bad = tmp_path / "broken.zip"
    with zipfile.ZipFile(bad, "w") as z:
        z.writestr("data", json.dumps({"policy_class": {":type:": "<class 'abc.ABCMeta'>"}}))
        z.writestr("policy.pth", b"\0" * 64)
    assert main(["record", str(bad), "--out", str(tmp_path / "x.gif")]) == 2
    err = capsys.readouterr().err
    assert f"{bad}: is a Stable-Baselines3 model zip whose policy class (not a plain class reference)" in err
    assert "Traceback" not in err


def test_watch_an_sb3_zip_in_a_window(zips, xvfb):
    """The live window (Xvfb, as tests/test_watch.py) flies the zip's own predict actions."""
    res = watch_cli("watch", str(zips["SAC"]), "--env-kwargs", "max_steps=15", "--hold", "0",
                    "--max-frames", "40", "--fps", "500", env=xvfb)
    assert res.returncode == 0, res.stderr
    assert f"watched {zips['SAC']} in simple" in res.stdout
    first = by_hand(zips["SAC"], "SAC", 1, 0, max_steps=15)
    found = re.findall(r"episode (\d): (\w+) after (\d+) steps", res.stdout)
    assert found[0] == ("1", first[0][0], str(first[0][1]))


def test_an_exported_zip_flies_with_the_actors_own_actions(tmp_path):
    """``agents.export.export_sb3`` -> this reader: the shipped actor's actions come back."""
    from agents.export import export_sb3

    env = gym.make(uavsim.ENV_ID)
    out = export_sb3("mptd3-simple", tmp_path / "m.zip", observation_space=env.observation_space)
    obs = observations(16, spread=1.0)
    flown = models.load_policy(out)
    models.check_spaces(out, flown, env)
    np.testing.assert_allclose(flown(obs), models.load_policy("mptd3-simple")(obs), rtol=0, atol=1e-5)
    env.close()


def test_sac_with_gsde_is_refused_with_what_to_do(tmp_path):
    env = gym.make(uavsim.ENV_ID)
    path = tmp_path / "sac-sde.zip"
    sb3.SAC("MlpPolicy", env, use_sde=True, **tiny(buffer_size=10)).save(path)
    env.close()
    with pytest.raises(sb3_interop.Sb3ZipError, match=r"sac-sde.zip: a SAC model trained with gSDE \(use_sde\): not "
                                                      r"rebuilt here; to fly it anyway, run it with stable_baselines3"):
        sb3_interop.load(path)
