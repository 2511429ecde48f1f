"""tools/density_seeds.py: an arm's seeds against a reference on one density suite, with the
per-seed and seed-mean paired differences computed here by hand."""
import importlib.util
import json
from pathlib import Path

import pytest

pytest.importorskip("rliable")

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("density_seeds", ROOT / "tools" / "density_seeds.py")
ds = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(ds)

# four layouts: two sparse (10 % covered), two dense (40 %); capture rates by model
RATES = {"ref": [1.0, 0.9, 0.5, 0.3], "a0": [1.0, 1.0, 0.7, 0.4], "a1": [0.9, 0.9, 0.6, 0.5], "a2": [1.0, 0.8, 0.5, 0.6]}
DENSITY = [0.1, 0.1, 0.4, 0.4]


def _bench(path, models, suite="s"):
    rows = [{"model": m, "level": i // 2, "slot": i % 2, "density": DENSITY[i], "success": RATES[m][i],
             "tracking": 1.0, "episodes": 10} for m in models for i in range(4)]
    path.write_text(json.dumps({"kind": "uavsim maps benchmark", "suite": suite, "episodes": 10,
                                "episode_seeding": "x", "results": rows}))
    return path


def test_seed_and_arm_differences_are_the_hand_computed_ones(tmp_path, capsys):
    a = _bench(tmp_path / "a.json", ["ref", "a0"])
    b = _bench(tmp_path / "b.json", ["a1", "a2"])
    out = tmp_path / "arms.json"
    assert ds.main([str(a), str(b), "--reference", "ref", "--arm", "arm=a0,a1,a2", "--out", str(out)]) == 0
    result = json.loads(out.read_text())
    parts = {p["part"]: p for p in result["parts"]}
    assert set(parts) == {"all", "<= 30 %", "> 30 %"}
    arm = parts["all"]["arms"]["arm"]
    # a0 - ref per layout: 0, .1, .2, .1 -> mean .1; better on 3 layouts, worse on none
    assert arm["seeds"][0]["diff"] == pytest.approx(0.1)
    assert (arm["seeds"][0]["better"], arm["seeds"][0]["worse"]) == (3, 0)
    # seed mean per layout: .9667, .9, .6, .5 minus ref -> -.0333, 0, .1, .2 -> mean .0667
    assert arm["paired_seed_mean"]["diff"] == pytest.approx((-1 / 30 + 0 + 0.1 + 0.2) / 4)
    assert arm["rliable"]["mean"]["point"] == pytest.approx(sum(sum(RATES[m]) for m in ("a0", "a1", "a2")) / 12)
    dense = parts["> 30 %"]["arms"]["arm"]
    assert dense["seeds"][2]["diff"] == pytest.approx(((0.5 - 0.5) + (0.6 - 0.3)) / 2)
    assert parts["> 30 %"]["reference_mean"] == pytest.approx(0.4)
    assert "seed-mean paired" in capsys.readouterr().out


def test_an_arm_as_the_reference_is_paired_by_its_seed_mean(tmp_path):
    a = _bench(tmp_path / "a.json", ["ref", "a0", "a1", "a2"])
    out = tmp_path / "arms.json"
    assert ds.main([str(a), "--reference", "base=ref,a0", "--arm", "arm=a1,a2", "--out", str(out)]) == 0
    result = json.loads(out.read_text())
    assert result["reference"] == "base" and result["reference_models"] == ["ref", "a0"]
    whole = next(p for p in result["parts"] if p["part"] == "all")
    base = [(r + s) / 2 for r, s in zip(RATES["ref"], RATES["a0"])]  # 1.0, .95, .6, .35
    assert whole["reference_mean"] == pytest.approx(sum(base) / 4)
    arm = whole["arms"]["arm"]
    # a1 - base: -.1, -.05, 0, .15; the arm's seed mean (.95, .85, .55, .55) - base: -.05, -.1, -.05, .2
    assert arm["seeds"][0]["diff"] == pytest.approx(0.0)
    assert (arm["seeds"][0]["better"], arm["seeds"][0]["worse"]) == (1, 2)
    assert arm["paired_seed_mean"]["diff"] == pytest.approx(0.0)
    # the reference arm's own interval comes from its two seeds: not a point
    rr = whole["reference_rliable"]["mean"]
    assert rr["point"] == pytest.approx(sum(base) / 4) and rr["low"] < rr["point"] < rr["high"]
    with pytest.raises(SystemExit):
        ds.main([str(a), "--reference", "base=", "--arm", "arm=a1"])


def test_another_suite_or_a_missing_model_is_refused_by_name(tmp_path):
    a = _bench(tmp_path / "a.json", ["ref", "a0"])
    other = _bench(tmp_path / "o.json", ["a1"], suite="other")
    with pytest.raises(SystemExit, match="another suite"):
        ds.main([str(a), str(other), "--reference", "ref", "--arm", "arm=a0,a1"])
    with pytest.raises(SystemExit, match="'a9' is not in the results"):
        ds.main([str(a), "--reference", "ref", "--arm", "arm=a0,a9"])
