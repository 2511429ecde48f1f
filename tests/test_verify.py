"""``tools/reproduce.py verify``: a committed test re-run with today's code, episode by episode."""
from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import pytest

pytest.importorskip("torch")

from research import reproduce  # noqa: E402
from uavsim.app.evaluation import verify
from uavsim.app.evaluation.checkpoint import evaluate_checkpoint  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
MODEL = "runs/repro/td3-s0/checkpoint.pt"  # committed with the reproduction, not replaced by a shipping
SWAP = {"c": "t", "t": "c", "x": "c", "o": "c"}


@pytest.fixture(scope="module")
def tiny_eval(tmp_path_factory):
    """A 5-episode test of the shipped actor on complex, written the way `uavsim evaluate` writes it."""
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(1)
    out = tmp_path_factory.mktemp("eval") / "eval-complex.json"
    evaluate_checkpoint(ROOT / MODEL, scenario="complex", episodes=5, seed=12345, out=out, workers=1, noise=False)
    torch.set_num_threads(before)
    data = json.loads(out.read_text())
    data["meta"]["checkpoint"] = MODEL  # as committed files name it: relative to the checkout
    return data


def _put(tmp_path: Path, data: dict, name: str = "eval-complex.json") -> Path:
    path = tmp_path / name
    path.write_text(json.dumps(data, indent=2))
    return path


def test_an_untouched_file_reports_no_difference(tmp_path, tiny_eval, capsys):
    path = _put(tmp_path, tiny_eval)
    r = verify.verify_file(path, ROOT)
    assert r.same and r.per_episode and r.differing == [] and r.episodes == 5
    assert verify.verify([str(path)], ROOT, episodes=None, write=False) == 0
    assert ", 0 differ" in capsys.readouterr().out


def test_a_tampered_episode_is_named_with_its_old_and_new_outcome(tmp_path, tiny_eval, capsys):
    data = json.loads(json.dumps(tiny_eval))
    letters = data["per_episode"]["outcomes"]
    was, steps = letters[3], data["per_episode"]["steps"][3]
    data["per_episode"]["outcomes"] = letters[:3] + SWAP[was] + letters[4:]
    path = _put(tmp_path, data)
    r = verify.verify_file(path, ROOT)
    assert r.differing == [{"index": 3, "seed": 12345 + 3, "old": (SWAP[was], steps), "new": (was, steps)}]
    assert not r.same
    assert verify.verify([str(path)], ROOT, episodes=None, write=False) == 1
    assert f"1 differ: #3 (seed 12348) {SWAP[was]}/{steps} -> {was}/{steps}" in capsys.readouterr().out
    # the first 3 episodes alone do not reach it
    assert verify.verify_file(path, ROOT, episodes=3).differing == []


def test_a_file_without_per_episode_compares_counts_and_write_stores_the_record(tmp_path, tiny_eval):
    data = json.loads(json.dumps(tiny_eval))
    del data["per_episode"]
    # one timeout more and one capture fewer than flown, as an older file measured elsewhere might say
    data["outcomes"]["timeout"] += 1
    data["outcomes"]["captured"] -= 1
    data["mean_steps"] += 1.0
    path = _put(tmp_path, data)
    r = verify.verify_file(path, ROOT)
    assert not r.per_episode and not r.same
    assert r.counts == {"captured": (tiny_eval["outcomes"]["captured"] - 1, tiny_eval["outcomes"]["captured"]),
                        "timeout": (tiny_eval["outcomes"]["timeout"] + 1, tiny_eval["outcomes"]["timeout"])}
    assert r.mean_steps == (pytest.approx(tiny_eval["mean_steps"] + 1.0), pytest.approx(tiny_eval["mean_steps"]))
    with pytest.raises(ValueError, match="--write needs all 5 episodes"):
        verify.verify_file(path, ROOT, episodes=2, write=True)
    assert verify.verify_file(path, ROOT, write=True).written
    fixed = json.loads(path.read_text())
    assert fixed["per_episode"] == tiny_eval["per_episode"] and fixed["outcomes"] == tiny_eval["outcomes"]
    assert fixed["meta"]["checkpoint"] == MODEL and fixed["meta"]["measured_on"] == verify.cpu_description()
    assert verify.verify_file(path, ROOT).same  # and now it verifies


def test_a_checkpoint_beside_the_file_is_found_there(tmp_path, tiny_eval):
    shutil.copy(ROOT / MODEL, tmp_path / "actor.pt")  # any policy file
    data = json.loads(json.dumps(tiny_eval))
    data["meta"]["checkpoint"] = "actor.pt"  # as a sweep trial names its checkpoint.pt
    assert verify.resolve_checkpoint(_put(tmp_path, data), "actor.pt", ROOT) == tmp_path / "actor.pt"
    with pytest.raises(ValueError, match=r"meta.checkpoint 'gone.pt': no such file"):
        verify.resolve_checkpoint(tmp_path / "eval.json", "gone.pt", ROOT)


def test_bad_files_are_refused_with_the_reason(tmp_path, tiny_eval):
    data = json.loads(json.dumps(tiny_eval))
    data["meta"]["seeding"] = "one generator for all episodes"
    with pytest.raises(ValueError, match="meta.seeding"):
        verify.verify_file(_put(tmp_path, data), ROOT)
    data = json.loads(json.dumps(tiny_eval))
    data["per_episode"]["steps"].pop()
    with pytest.raises(ValueError, match="per_episode: outcomes and steps must both list all 5"):
        verify.verify_file(_put(tmp_path, data), ROOT)
    (tmp_path / "broken.json").write_text("{")
    with pytest.raises(ValueError, match="broken.json: cannot read it as JSON"):
        verify.verify_file(tmp_path / "broken.json", ROOT)


def test_the_verify_part_takes_files_and_options_in_any_order(tmp_path, tiny_eval, capsys):
    path = _put(tmp_path, tiny_eval)
    assert reproduce.main(["verify", str(path), "--episodes", "2"]) == 0
    out = capsys.readouterr().out
    assert "2 episodes, 0 differ" in out and "1 identical" in out


def test_default_files_are_the_committed_eval_files_study_trials_first():
    files = verify.default_files(ROOT)
    rel = [p.as_posix() for p in files]
    assert rel and rel[0].startswith("runs/sweeps/") and any(r.startswith("docs/results/eval-") for r in rel)
    assert all(Path(r).name.startswith("eval") and r.endswith(".json") for r in rel)


def test_the_summary_names_each_file_and_results_quote_it(tmp_path, tiny_eval):
    from research.report import VERIFY_FILE, cpu_paragraph

    data = json.loads(json.dumps(tiny_eval))
    letters = data["per_episode"]["outcomes"]
    data["per_episode"]["outcomes"] = SWAP[letters[0]] + letters[1:]
    data["outcomes"] = {o: sum(verify.LETTER_OUTCOMES[c] == o for c in data["per_episode"]["outcomes"])
                        for o in data["outcomes"]}
    same, tampered = _put(tmp_path, tiny_eval, "eval-a.json"), _put(tmp_path, data, "eval-b.json")
    summary = tmp_path / VERIFY_FILE
    assert verify.verify([str(same), str(tampered)], ROOT, episodes=None, write=False, summary=summary) == 1
    record = json.loads(summary.read_text())
    assert record["kind"] == verify.SUMMARY_KIND and [f["file"] for f in record["files"]] == [str(same), str(tampered)]
    assert [verify.moved_episodes(f) for f in record["files"]] == [0, 1]
    assert record["openblas_coretype"] == os.environ.get("OPENBLAS_CORETYPE")
    assert record["files"][1]["differing"][0]["index"] == 0
    stats = verify.record_stats(record)
    assert stats["files"] == 2 and stats["moved"] == 1 and stats["most_in_one_file"] == 1
    assert [(d["file"], d["index"]) for d in stats["flipped"]] == [(str(tampered), 0)]
    kind = f"{verify.LETTER_OUTCOMES[SWAP[letters[0]]]} -> {verify.LETTER_OUTCOMES[letters[0]]}"
    assert stats["other_outcome"] == {kind: 1} and stats["same_outcome_other_steps"] == 0
    text = " ".join(cpu_paragraph(tmp_path))
    assert "gave 1 of them exactly as recorded; 1 moved: " in text
    assert str(tampered) in text and str(same) not in text
    assert "a few episodes in 1000" in " ".join(cpu_paragraph(tmp_path / "nowhere"))  # no record: the reason alone
    # a re-run with other BLAS kernels, beside it: quoted with its episodes that ended at another step
    other = dict(record, measured_on="this CPU, OpenBLAS kernels for Prescott", openblas_coretype="Prescott")
    other["files"] = [dict(record["files"][0], differing=[{"index": 2, "seed": 12347, "old": ["c", 100],
                                                            "new": ["c", 101]}])]
    (tmp_path / "verify-prescott.json").write_text(json.dumps(other))
    text = " ".join(cpu_paragraph(tmp_path))
    assert "(`OPENBLAS_CORETYPE=Prescott`, SSE3)" in text and "`docs/results/verify-prescott.json`" in text
    assert "1 moved; 1 episode ended at another step with the same outcome and 0 with another" in text
    other["files"].append(record["files"][1])  # and one whose outcome changed: named with its steps
    (tmp_path / "verify-prescott.json").write_text(json.dumps(other))
    old, new = record["files"][1]["differing"][0]["old"], record["files"][1]["differing"][0]["new"]
    named = (f"episode 0 of `eval-b.json`, {verify.LETTER_OUTCOMES[old[0]].replace('_', ' ')} at step {old[1]} → "
             f"{verify.LETTER_OUTCOMES[new[0]].replace('_', ' ')} at step {new[1]}")
    assert named in " ".join(cpu_paragraph(tmp_path))


def test_flips_tell_step_changes_from_outcome_changes():
    r = verify.Verified(Path("f.json"), 3, True, differing=[
        {"index": 0, "seed": 0, "old": ("c", 10), "new": ("c", 11)},
        {"index": 1, "seed": 1, "old": ("t", 500), "new": ("c", 488)}])
    assert verify.flips([r]) == {"same outcome, other steps": 1, "timeout -> captured": 1}


def test_the_cpu_description_names_forced_blas_kernels(monkeypatch):
    monkeypatch.delenv("OPENBLAS_CORETYPE", raising=False)
    plain = verify.cpu_description()
    monkeypatch.setenv("OPENBLAS_CORETYPE", "Prescott")
    assert verify.cpu_description() == plain + ", OpenBLAS kernels for Prescott"


def test_moved_episodes_of_a_file_without_per_episode_is_half_the_count_changes():
    entry = {"per_episode": False, "differing": [], "counts": {"captured": [1000, 998], "timeout": [0, 2]}}
    assert verify.moved_episodes(entry) == 2
