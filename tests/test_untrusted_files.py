"""Every kind of file uavsim reads from a user, in a hostile version: each is refused with a message
naming the file and what is wrong, and nothing in it is executed (docs/RELIABILITY.md, "What we trust").

The kinds: training checkpoints and exported actors (``agents/checkpoint.py``), Stable-Baselines3
zips (``uavsim/app/sb3_interop.py``), ONNX files (read by nothing: refused as checkpoints),
``--config`` files (``agents/config.py``, ``uavsim/app/train_config.py``), sweep files
(``uavsim/app/sweep/spec.py``), scenario files (``uavsim/scenario/reading.py``), editor event
scripts (``uavsim/app/editor/script.py``) and model folders on ``UAVSIM_MODEL_PATH``
(``agents/modelpath.py``). The hostile versions: a pickle whose unpickling runs
``os.system("touch MARKER")`` (the marker must not appear, and no ``pickle.find_class``,
``os.system`` or subprocess audit event may fire while the file is read), paths that escape
(symbolic links out of a model folder, ``..``, ``$ref``/``$schema`` pointing elsewhere), huge
files (a sparse 5 GB file, zip entries claiming gigabytes, a real deflate bomb whose header lies),
JSON nested 100,000 deep, FIFOs and symbolic link loops (which must not block), and wrong types.
Each case goes through the real dispatcher (``uavsim.app.cli.main``) or the reader's own API.
"""
from __future__ import annotations

import base64
import io
import json
import os
import pickle
import struct
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
ACTOR = ROOT / "models" / "mptd3-simple" / "actor.pt"
DEEP = "[" * 100_000 + "]" * 100_000
DEEP_OBJECT = '{"a": ' * 100_000 + "1" + "}" * 100_000
GB5 = 5 * 2 ** 30

# ----------------------------------------------------------------------------- the payload
_AUDIT = {"on": False, "events": []}
_WATCHED = ("pickle.find_class", "os.system", "subprocess.Popen", "os.exec", "os.posix_spawn", "os.spawn",
            "socket.connect", "urllib.Request")


def _audit(event, args):
    if _AUDIT["on"] and event.startswith(_WATCHED):
        _AUDIT["events"].append((event, repr(args)[:200]))


sys.addaudithook(_audit)  # audit hooks cannot be removed: this one records only while a case reads


class _Payload:
    """Unpickling this runs ``touch MARKER``: what a hostile pickle does."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


@pytest.fixture
def marker(tmp_path):
    return tmp_path / "PAYLOAD-RAN"


def test_the_payload_is_live(marker, tmp_path):
    """The payload is real: unpickled, it makes the marker (so its absence below means something)."""
    pickle.loads(pickle.dumps(_Payload(marker)))
    assert marker.exists()


def _torch_bytes(obj) -> bytes:
    import torch

    buffer = io.BytesIO()
    torch.save(obj, buffer)
    return buffer.getvalue()


def _claims(raw: bytes, size: int, name: str | None = None) -> bytes:
    """The zip ``raw`` with its central directory's uncompressed size of entry ``name`` (every
    entry when None) set to ``size`` (< 4 GiB): a header that claims what the bytes do not hold."""
    out = bytearray(raw)
    at = out.find(b"PK\x01\x02")
    while at >= 0:
        n, m, k = struct.unpack_from("<HHH", out, at + 28)
        entry = bytes(out[at + 46:at + 46 + n]).decode()
        if name is None or entry == name or entry.endswith("/" + name):
            struct.pack_into("<I", out, at + 24, size)
        at = out.find(b"PK\x01\x02", at + 46 + n + m + k)
    return bytes(out)


def _replace_member(raw: bytes, suffix: str, new: bytes, compress=zipfile.ZIP_STORED) -> bytes:
    out = io.BytesIO()
    with zipfile.ZipFile(io.BytesIO(raw)) as src, zipfile.ZipFile(out, "w") as dst:
        for info in src.infolist():
            data = new if info.filename.endswith(suffix) else src.read(info)
            dst.writestr(info.filename, data, compress_type=compress if info.filename.endswith(suffix) else None)
    return out.getvalue()


def _deep_pickle(depth: int) -> bytes:
    """A pickle of a list nested ``depth`` deep (built from opcodes: ``pickle.dumps`` would recurse)."""
    return b"\x80\x02" + b"]" * depth + b"a" * (depth - 1) + b"."


def _sparse(path: Path, size: int = GB5) -> Path:
    with path.open("wb") as f:
        f.truncate(size)  # no disk used: a 5 GB claim a careless reader would load into memory
    return path


def _loop(path: Path) -> Path:
    os.symlink(path.name, path)
    return path


def _cli(argv, capsys):
    from uavsim.app.cli import main

    capsys.readouterr()
    try:
        rc = main([str(a) for a in argv])
    except SystemExit as exc:
        rc = exc.code
    out, err = capsys.readouterr()
    assert "Traceback" not in out + err, err[-3000:]
    return rc, out, err


def _refused(argv, capsys, *fragments):
    rc, out, err = _cli(argv, capsys)
    assert rc not in (0, None), out + err
    for fragment in fragments:
        assert fragment in out + err, f"{fragment!r} not in:\n{(out + err)[-2000:]}"


# ----------------------------------------------------------------------------- checkpoints, actors
def _checkpoint_cases(d: Path, marker: Path):
    """(case, file, message fragment after "FILE: ") for ``uavsim evaluate FILE``."""
    from agents.checkpoint import FORMAT, FORMAT_VERSION

    actor = {"format": FORMAT, "format_version": FORMAT_VERSION, "kind": "actor", "algo": "mptd3", "config": {},
             "spaces": {"obs_dim": 20, "act_dim": 2, "action_low": [-1, -1], "action_high": [1, 1]}}
    cases = []

    def add(case, name, raw, fragment):
        path = d / name
        path.write_bytes(raw)
        cases.append((case, path, fragment))

    add("pickle-in-a-torch-file", "payload.pt", _torch_bytes({**actor, "actor": {"net.0.weight": _Payload(marker)}}),
        "not a readable checkpoint (truncated or corrupt?): Weights only load failed")
    add("plain-pickle", "plain.pt", pickle.dumps(_Payload(marker)),
        "not a readable checkpoint (truncated or corrupt?): not a torch zip file")
    add("records-claim-4-gb", "claims.pt", _claims(ACTOR.read_bytes(), 0xFFFF0000, "data.pkl"),
        "not a readable checkpoint (truncated or corrupt?): its records claim")
    add("pickle-nested-100k-deep", "deep.pt", _replace_member(_torch_bytes([1]), "data.pkl", _deep_pickle(100_000)),
        "not a uavsim.agents checkpoint or actor file")
    add("wrong-type", "list.pt", _torch_bytes([1, 2, 3]), "not a uavsim.agents checkpoint or actor file")
    add("json-as-checkpoint", "config.pt", b'{"kind": "actor"}', "not a readable checkpoint")
    cases.append(("sparse-5-gb", _sparse(d / "huge.pt"), "larger than 1,073,741,824 bytes"))
    cases.append(("symlink-loop", _loop(d / "loop.pt"), "cannot read: a symbolic link loop"))
    fifo = d / "fifo.pt"
    os.mkfifo(fifo)
    cases.append(("fifo", fifo, "cannot read: not a regular file (a FIFO"))
    return cases


CHECKPOINT_CASES = ["pickle-in-a-torch-file", "plain-pickle", "records-claim-4-gb", "pickle-nested-100k-deep",
                    "wrong-type", "json-as-checkpoint", "sparse-5-gb", "symlink-loop", "fifo"]


@pytest.mark.parametrize("case", CHECKPOINT_CASES)
@pytest.mark.parametrize("command", ["evaluate", "record"])
def test_a_hostile_checkpoint_or_actor_file_is_refused(tmp_path, marker, capsys, one_torch_thread, case, command):
    [(_, path, fragment)] = [c for c in _checkpoint_cases(tmp_path, marker) if c[0] == case]
    argv = [command, path, "--out", tmp_path / ("r.json" if command == "evaluate" else "r.gif")]
    argv += ["--episodes", "1"]
    with _watching(marker):
        _refused(argv, capsys, f"{path}: {fragment}")


def test_the_python_api_refuses_them_too(tmp_path, marker):
    import agents
    from agents.checkpoint import CheckpointError, load_checkpoint

    for case, path, fragment in _checkpoint_cases(tmp_path, marker):
        for reader in (agents.load_policy, load_checkpoint):
            with _watching(marker), pytest.raises(CheckpointError) as err:
                reader(path)
            assert str(err.value).startswith(f"{path}: ") and fragment in str(err.value), (case, str(err.value))


class _watching:
    """``watched`` as a context manager, for loops over cases."""

    def __init__(self, marker):
        self.marker = marker

    def __enter__(self):
        _AUDIT["events"].clear()
        _AUDIT["on"] = True

    def __exit__(self, *exc):
        _AUDIT["on"] = False
        assert not self.marker.exists(), "the payload ran"
        assert not _AUDIT["events"], f"a hostile file made the reader do {_AUDIT['events']}"


def test_an_onnx_file_is_read_by_nothing(tmp_path, capsys, marker):
    """No command flies an ONNX file (export writes them; nothing reads one a user gives)."""
    onnx = tmp_path / "actor.onnx"
    onnx.write_bytes(b"\x08\x07\x12\x07pytorch\x1a\x052.6.0:" + pickle.dumps(_Payload(marker)))
    with _watching(marker):
        _refused(["evaluate", onnx, "--episodes", "1", "--out", tmp_path / "r.json"], capsys,
                 f"{onnx}: not a readable checkpoint (truncated or corrupt?)")


# ----------------------------------------------------------------------------- SB3 zips
def _sb3_base(tmp_path) -> bytes:
    sb3 = pytest.importorskip("stable_baselines3")
    import gymnasium as gym

    import uavsim

    env = gym.make(uavsim.ENV_ID)
    path = tmp_path / "base.zip"
    sb3.TD3("MlpPolicy", env, policy_kwargs={"net_arch": [8]}, buffer_size=10, seed=0, device="cpu").save(path)
    env.close()
    return path.read_bytes()


def _with_data(raw: bytes, change) -> bytes:
    with zipfile.ZipFile(io.BytesIO(raw)) as z:
        data = json.loads(z.read("data"))
    return _replace_member(raw, "data", json.dumps(change(data)).encode())


def _serialized(marker) -> str:
    return base64.b64encode(pickle.dumps(_Payload(marker))).decode()


def test_an_sb3_zip_with_a_pickled_payload_flies_without_running_it(tmp_path, marker, capsys, one_torch_thread):
    """The reported attack: ``observation_space``'s ``:serialized:`` field replaced by a payload.
    The zip flies (its spaces come from the plain fields) and the payload never runs."""
    evil = tmp_path / "evil.zip"
    evil.write_bytes(_with_data(_sb3_base(tmp_path), lambda d: {
        **d, "observation_space": {**d["observation_space"], ":serialized:": _serialized(marker)},
        "action_space": {**d["action_space"], ":serialized:": _serialized(marker)},
        "lr_schedule": {":type:": "<class 'function'>", ":serialized:": _serialized(marker)}}))
    with _watching(marker):
        rc, out, err = _cli(["evaluate", evil, "--scenario", "simple", "--episodes", "1", "--env-kwargs",
                             "max_steps=5", "--out", tmp_path / "r.json"], capsys)
    assert rc == 0, err
    assert "sb3-td3 on simple, 1 episodes" in out


def _sb3_cases(tmp_path, marker):
    base = _sb3_base(tmp_path)
    bomb = io.BytesIO()
    with zipfile.ZipFile(bomb, "w") as z:  # 64 MB of zeros deflated to ~64 kB, its header says 100 bytes
        with zipfile.ZipFile(io.BytesIO(base)) as src:
            for info in src.infolist():
                if info.filename == "data":
                    z.writestr("data", b" " * (64 << 20), compress_type=zipfile.ZIP_DEFLATED)
                else:
                    z.writestr(info.filename, src.read(info))
    cases = {
        "payload-as-policy-class": (_with_data(base, lambda d: {**d, "policy_class": {
            ":type:": "<class 'abc.ABCMeta'>", ":serialized:": _serialized(marker)}}),
            "is a Stable-Baselines3 model zip whose policy class (not a plain class reference) is none of"),
        "payload-as-policy.pth": (_replace_member(base, "policy.pth", _torch_bytes({"actor.mu.0.weight": _Payload(marker)})),
                                  "entry 'policy.pth' is not a readable state dict of tensors: Weights only load"),
        "plain-pickle-as-policy.pth": (_replace_member(base, "policy.pth", pickle.dumps(_Payload(marker))),
                                       "entry 'policy.pth' is refused: not a torch zip file"),
        "data-claims-4-gb": (_claims(base, 0xFFFF0000, "data"), "entry 'data' claims 4,294,901,760 bytes"),
        "deflate-bomb-with-lying-header": (_claims(bomb.getvalue(), 100, "data"),
                                           "entry 'data' is unreadable (corrupt zip?): Bad CRC-32"),  # stopped after 100 bytes
        "policy-records-claim-4-gb": (_replace_member(base, "policy.pth", _claims(_torch_bytes({}), 0xFFFF0000)),
                                      "entry 'policy.pth' is refused: its records claim"),
        "data-nested-100k-deep": (_replace_member(base, "data", DEEP_OBJECT.encode()), "entry 'data' is JSON nested too deep"),
        "data-wrong-type": (_replace_member(base, "data", b"[1, 2]"), "entry 'data' must be a JSON object, got list"),
        "space-wrong-type": (_with_data(base, lambda d: {**d, "observation_space": {
            **d["observation_space"], "_shape": "20"}}), "data: observation_space._shape: expected a flat size"),
        "bounds-wrong-type": (_with_data(base, lambda d: {**d, "action_space": {
            **d["action_space"], "low": "[os.system('x') -1.]"}}), "data: action_space.low: expected 2 numbers"),
    }
    return base, cases


SB3_CASES = ["payload-as-policy-class", "payload-as-policy.pth", "plain-pickle-as-policy.pth", "data-claims-4-gb",
             "deflate-bomb-with-lying-header", "policy-records-claim-4-gb", "data-nested-100k-deep", "data-wrong-type",
             "space-wrong-type", "bounds-wrong-type"]


def test_hostile_sb3_zips_are_refused_naming_the_file(tmp_path, marker, capsys, one_torch_thread):
    _, cases = _sb3_cases(tmp_path, marker)
    assert sorted(cases) == sorted(SB3_CASES)
    for case, (raw, fragment) in cases.items():
        path = tmp_path / f"{case}.zip"
        path.write_bytes(raw)
        with _watching(marker):
            _refused(["evaluate", path, "--episodes", "1", "--out", tmp_path / "r.json"], capsys, f"{path}: {fragment}")


def test_a_huge_zip_is_refused_unread(tmp_path, marker, capsys):
    from uavsim.app.zoo import sb3

    path = tmp_path / "huge.zip"
    path.write_bytes(b"PK\x03\x04")
    _sparse(path, GB5)
    with pytest.raises(sb3.Sb3ZipError, match=r"huge.zip: 5,368,709,120 bytes, over the 1,073,741,824"):
        sb3.load(path)


def test_no_sb3_load_runs_on_a_user_zip(tmp_path, marker, monkeypatch, capsys, one_torch_thread):
    """Whatever the zip, stable_baselines3 is never asked to load it (its load unpickles)."""
    sb3 = pytest.importorskip("stable_baselines3")
    evil = tmp_path / "e.zip"
    evil.write_bytes(_sb3_base(tmp_path))

    def forbidden(*a, **k):
        raise AssertionError("stable_baselines3 load called on a user's zip")

    for name in ("TD3", "SAC", "PPO", "A2C", "DDPG"):
        monkeypatch.setattr(getattr(sb3, name), "load", forbidden)
    monkeypatch.setattr("stable_baselines3.common.save_util.load_from_zip_file", forbidden)
    with _watching(marker):
        rc, _, err = _cli(["evaluate", evil, "--episodes", "1", "--env-kwargs", "max_steps=3",
                           "--out", tmp_path / "r.json"], capsys)
    assert rc == 0, err


# ----------------------------------------------------------------------------- JSON files a user writes
def _json_cases(d: Path, marker: Path):
    """(case, file, fragment): the same hostile files for every JSON reader."""
    cases = []
    for case, name, content, fragment in (
        ("nested-100k-deep", "deep.json", DEEP, "nested too deep"),
        ("object-nested-100k-deep", "deepobj.json", DEEP_OBJECT, "nested too deep"),
        ("pickle-payload", "payload.json", pickle.dumps(_Payload(marker)), "not UTF-8 text"),
        ("wrong-type", "list.json", "[1, 2, 3]", None),
    ):
        path = d / name
        (path.write_bytes if isinstance(content, bytes) else path.write_text)(content)
        cases.append((case, path, fragment))
    cases.append(("sparse-5-gb", _sparse(d / "huge.json"), "larger than"))
    cases.append(("symlink-loop", _loop(d / "loop.json"), "a symbolic link loop"))
    fifo = d / "fifo.json"
    os.mkfifo(fifo)  # reading it would block for ever
    cases.append(("fifo", fifo, "FIFO"))
    return cases


JSON_CASES = ["nested-100k-deep", "object-nested-100k-deep", "pickle-payload", "wrong-type", "sparse-5-gb",
              "symlink-loop", "fifo"]
WRONG_TYPE = {"config": "a config must be a JSON object", "config-td3": "a config must be a JSON object",
              "sweep": "the sweep must be a JSON object", "scenario": "a scenario must be a JSON object {...}, got a list",
              "events": "an event must be a JSON object"}


def _json_argv(reader, path, tmp_path):
    if reader == "config":
        return ["train", "--config", path, "--episodes", "1", "--out", tmp_path / "run", "--no-progress"]
    if reader == "config-td3":
        return ["train", "--algo", "td3", "--config", path, "--episodes", "1", "--out", tmp_path / "run"]
    if reader == "sweep":
        return ["sweep", "--check", path]
    if reader == "scenario":
        return ["scenario", "check", path]
    raise AssertionError(reader)


@pytest.mark.parametrize("reader", ["config", "config-td3", "sweep", "scenario"])
def test_hostile_json_files_are_refused_by_every_reader(tmp_path, marker, capsys, reader):
    """``--config`` (a run's config or an agent config), sweep files, scenario files: a FIFO does not
    block, a 5 GB file is not read, 100k-deep nesting is an error, a pickle is not UTF-8 JSON."""
    for case, path, fragment in _json_cases(tmp_path, marker):
        if case == "wrong-type":
            fragment = WRONG_TYPE[reader]
        if reader == "scenario" and case.endswith("nested-100k-deep"):
            fragment = "nested more than 32 levels deep"
        if reader == "scenario" and case == "fifo":
            fragment = "not a file (a FIFO"
        with _watching(marker):
            _refused(_json_argv(reader, path, tmp_path), capsys, str(path), fragment)
        assert not (tmp_path / "run").exists(), case


def test_hostile_editor_event_scripts_are_refused(tmp_path, marker):
    from uavsim.app.editor import script

    for case, path, fragment in _json_cases(tmp_path, marker):
        if case == "wrong-type":
            fragment = "an event must be a JSON object, got [1, 2, 3]"
        with _watching(marker), pytest.raises(script.ScriptError) as err:
            script.read(path)
        assert str(err.value).startswith(str(path)) and fragment in str(err.value), (case, str(err.value))
    long = tmp_path / "long.jsonl"
    long.write_text(json.dumps(list(range(100_000))) + "\n")
    with pytest.raises(script.ScriptError) as err:
        script.read(long)
    assert len(str(err.value)) < 300  # a megabyte line is not echoed back whole


def test_the_python_api_readers_refuse_them_too(tmp_path, marker):
    import gymnasium as gym

    import uavsim
    from agents.config import load_config
    from uavsim.app.sweep.spec import SweepError, load_sweep
    from uavsim.app.training.config import read_config_file
    from uavsim.scenario import ScenarioError

    for case, path, _ in _json_cases(tmp_path, marker):
        for reader, error in ((lambda p: load_config("td3", p), ValueError), (read_config_file, ValueError),
                              (load_sweep, SweepError), (lambda p: gym.make(uavsim.ENV_ID, scenario=str(p)),
                                                         ScenarioError)):
            with _watching(marker), pytest.raises(error) as err:
                reader(path)
            assert str(path) in str(err.value), (case, str(err.value))


def test_schema_and_ref_values_are_never_followed(tmp_path, marker, capsys):
    """``$schema`` is a label for editors: neither it nor a ``$ref`` a file holds is opened or fetched."""
    bait = tmp_path / "bait.json"
    bait.write_text('{"arena": {"width": 1}}')
    ok = tmp_path / "schema-elsewhere.json"
    ok.write_text(json.dumps({"$schema": bait.as_uri(), "name": "s"}))
    remote = tmp_path / "schema-remote.json"
    remote.write_text(json.dumps({"$schema": "http://127.0.0.1:9/scenario.schema.json", "name": "s"}))
    ref = tmp_path / "ref.json"
    ref.write_text(json.dumps({"$ref": str(bait), "arena": {"$ref": bait.as_uri()}}))
    opened = []

    def hook(event, args):
        if event == "open" and "bait" in str(args[0]):
            opened.append(args[0])

    sys.addaudithook(hook)
    with _watching(marker):
        rc, out, err = _cli(["scenario", "check", ok, remote], capsys)
        assert rc == 0 and f"OK  {ok}" in out and f"OK  {remote}" in out, out + err
        _refused(["scenario", "check", ref], capsys, f"{ref}: $ref: unknown key")
        import gymnasium as gym

        import uavsim

        env = gym.make(uavsim.ENV_ID, scenario=str(ok))
        assert env.unwrapped.scenario.arena.width != 1  # the bait's width was not read
        env.close()
    assert opened == [], f"opened {opened}"


def test_a_sweep_cannot_name_a_folder_outside_its_root(tmp_path, capsys):
    for name in ("../../outside", "/tmp/abs", ".."):
        sweep = tmp_path / "s.json"
        sweep.write_text(json.dumps({"name": name, "episodes": 1}))
        _refused(["sweep", "--check", sweep], capsys, f"{sweep}: name: must be a folder name")
        sweep.write_text(json.dumps({"episodes": 1, "arms": [{"name": name}]}))
        _refused(["sweep", "--check", sweep], capsys, f"{sweep}: arms[0].name: must be a folder name")


# ----------------------------------------------------------------------------- model folders
@pytest.fixture
def model_path(tmp_path, monkeypatch):
    """A models folder on UAVSIM_MODEL_PATH, and a real actor outside it."""
    models = tmp_path / "models"
    outside = tmp_path / "elsewhere" / "stolen"
    models.mkdir()
    outside.mkdir(parents=True)
    (outside / "actor.pt").write_bytes(ACTOR.read_bytes())
    monkeypatch.setenv("UAVSIM_MODEL_PATH", str(models))
    return models, outside


def test_a_model_folder_that_links_elsewhere_is_refused(model_path, tmp_path, capsys, marker):
    from agents.modelpath import ModelPathError, find_model, model_names

    models, outside = model_path
    os.symlink(outside, models / "linked")  # the folder a link
    (models / "half").mkdir()
    os.symlink(outside / "actor.pt", models / "half" / "actor.pt")  # the file a link
    for name in ("linked", "half"):
        with pytest.raises(ModelPathError, match=rf"model '{name}': .*leads to .*stolen/actor.pt, outside the models "
                                                 rf"folder {models} \(a symbolic link\)"):
            find_model(name)
        _refused(["evaluate", name, "--episodes", "1", "--out", tmp_path / "r.json"], capsys,
                 f"model '{name}'", "outside the models folder")
        assert name not in model_names()
    (models / "inside").mkdir()
    (models / "inside" / "actor.pt").write_bytes(ACTOR.read_bytes())
    os.symlink(models / "inside", models / "alias-inside")  # a link within the folder is fine
    assert find_model("alias-inside") == models / "alias-inside" / "actor.pt"


def test_dot_names_are_paths_not_models(model_path, tmp_path, capsys, monkeypatch):
    from agents.modelpath import looks_like_name

    models, _ = model_path
    (models / "actor.pt").write_bytes(ACTOR.read_bytes())  # what models/.. /actor.pt would reach
    assert not looks_like_name("..") and not looks_like_name(".")
    monkeypatch.chdir(tmp_path)
    _refused(["evaluate", "..", "--episodes", "1", "--out", tmp_path / "r.json"], capsys,
             "..: cannot read: is a directory, not a file")


def test_a_hostile_model_in_a_model_folder_is_refused(model_path, tmp_path, capsys, marker):
    from agents.checkpoint import FORMAT

    models, _ = model_path
    (models / "evil").mkdir()
    (models / "evil" / "actor.pt").write_bytes(_torch_bytes({"format": FORMAT, "x": _Payload(marker)}))
    with _watching(marker):
        _refused(["evaluate", "evil", "--episodes", "1", "--out", tmp_path / "r.json"], capsys,
                 f"{models / 'evil' / 'actor.pt'}: not a readable checkpoint")
    card = models / "evil" / "MODEL_CARD.md"
    os.symlink("/etc/hostname", card)
    from uavsim.app.zoo import catalog as app_models

    (models / "evil" / "actor.pt").write_bytes(ACTOR.read_bytes())
    assert app_models.read_card("evil").title == "evil"  # a card linking out of the folder is not read


def test_a_hostile_aliases_file_is_skipped_with_a_warning(model_path, tmp_path):
    from agents.modelpath import ALIASES_FILE, ModelPathError, find_model

    models, outside = model_path
    (models / ALIASES_FILE).write_text(DEEP)
    with pytest.warns(UserWarning, match="nested too deep"):
        assert find_model("old-name") is None
    (models / ALIASES_FILE).write_text(json.dumps({"old": {"now": "../elsewhere/stolen"}}))
    with pytest.warns(UserWarning, match="'../elsewhere/stolen' is not a model name"):
        assert find_model("old") is None
    os.symlink(outside, models / "stolen")
    (models / ALIASES_FILE).write_text(json.dumps({"old": {"now": "stolen"}}))
    with pytest.warns(FutureWarning), pytest.raises(ModelPathError, match="outside the models folder"):
        find_model("old")


# ----------------------------------------------------------------------------- run folders
@pytest.fixture
def pendulum_run(tmp_path, capsys, one_torch_thread):
    run = tmp_path / "run"
    rc, _, err = _cli(["train", "--env", "Pendulum-v1", "--episodes", "1", "--out", run, "--no-progress",
                       "--no-tensorboard", "--set", "hidden_sizes=[8,8]"], capsys)
    assert rc == 0, err
    return run


def test_a_run_folder_with_a_hostile_config_is_not_resumed_nor_changed(pendulum_run, capsys, marker):
    config = pendulum_run / "config.json"
    config.write_text(DEEP)
    before = {p.name: p.read_bytes() for p in pendulum_run.iterdir() if p.is_file() and p.name != ".train.lock"}
    with _watching(marker):
        _refused(["train", "--resume", pendulum_run, "--episodes", "2", "--no-progress", "--no-tensorboard"], capsys,
                 f"{config}: JSON nested too deep to read")
        rc, out, err = _cli(["plot", pendulum_run, "--out", pendulum_run.parent / "p.png"], capsys)
    assert rc == 0, err  # a plot only labels the curve from config.json: the folder's name instead
    after = {p.name: p.read_bytes() for p in pendulum_run.iterdir() if p.is_file() and p.name != ".train.lock"}
    assert after == before


def test_a_replay_file_holding_pickles_is_refused(pendulum_run, marker):
    import numpy as np

    from agents.checkpoint import CheckpointError, load_checkpoint

    [replay] = pendulum_run.glob("checkpoint-replay-*.npz")
    with np.load(replay) as npz:
        arrays = {k: npz[k] for k in npz.files}
    arrays["obs"] = np.array([_Payload(marker)], dtype=object)  # np.savez pickles object arrays
    np.savez(replay, **arrays)
    with _watching(marker), pytest.raises(CheckpointError, match=rf"{replay}: not a readable replay file .*"
                                                                 "Object arrays cannot be loaded"):
        load_checkpoint(pendulum_run / "checkpoint.pt")
