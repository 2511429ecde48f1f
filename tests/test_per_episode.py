"""Every eval JSON records each episode (outcome letter and steps), on every path that writes one."""
from __future__ import annotations

import json
from collections import Counter

import pytest

pytest.importorskip("torch")

from uavsim.app.evaluation.results import LETTER_OUTCOMES, OUTCOME_LETTERS  # noqa: E402
from uavsim.app.evaluation.checkpoint import evaluate_checkpoint  # noqa: E402

MODEL = "runs/repro/td3-s0/checkpoint.pt"  # committed with the reproduction, not replaced by a shipping


def _check(data: dict) -> None:
    per = data["per_episode"]
    assert len(per["outcomes"]) == len(per["steps"]) == data["episodes"]
    counts = Counter(LETTER_OUTCOMES[c] for c in per["outcomes"])
    assert {o: counts.get(o, 0) for o in data["outcomes"]} == data["outcomes"]
    assert sum(per["steps"]) / data["episodes"] == pytest.approx(data["mean_steps"])


def test_outcome_letters_are_distinct():
    assert len(set(OUTCOME_LETTERS.values())) == len(OUTCOME_LETTERS)
    assert {OUTCOME_LETTERS[o] for o in ("captured", "collision", "out_of_bounds", "timeout")} == set("cxot")


def test_batched_and_sequential_paths_write_the_same_per_episode_record(tmp_path, one_torch_thread):
    files = {}
    for sequential in (False, True):
        out = tmp_path / f"eval-{sequential}.json"
        evaluate_checkpoint(MODEL, scenario="complex", episodes=6, seed=12345, out=out, workers=1,
                            sequential=sequential, noise=False)
        files[sequential] = json.loads(out.read_text())
        _check(files[sequential])
    assert files[True]["per_episode"] == files[False]["per_episode"]
    assert files[True]["meta"]["evaluator"] == "sequential" and files[False]["meta"]["evaluator"] == "batched"
    # the seeded episodes differ from one another: the record is per episode, not one value repeated
    assert len(set(files[True]["per_episode"]["steps"])) > 1
