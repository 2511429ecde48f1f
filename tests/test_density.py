"""The density suite (uavsim.app.density.suite) and its statistics (uavsim.app.density.flying)."""
import math

import numpy as np
import pytest

from uavsim import params as P
from uavsim.app.density import suite as D
from uavsim.app.density import flying as E
from uavsim.scenario import ScenarioError, load_scenario, obstacles_array

SMALL = D.SuiteSpec(levels=3, layouts=2, attempts=3, width=120.0, height=120.0, radius_min=10.0, radius_max=20.0)
"""A suite whose whole scan takes about a second."""


@pytest.fixture(scope="module")
def small_suite():
    return D.build_suite(SMALL)


def test_covered_fraction_by_hand():
    circles = [(20, 20, 10), (60, 60, 20)]
    assert D.covered_fraction(circles, 100, 100) == pytest.approx((100 * math.pi + 400 * math.pi) / 10_000)
    assert D.covered_fraction(np.zeros((0, 3)), 300, 300) == 0.0
    # the simple map: radii 20, 25, 15, 20, 15, 10, 12 -> sum r^2 = 2119
    sc = load_scenario("simple")
    assert D.covered_fraction(obstacles_array(sc), 300, 300) == pytest.approx(2119 * math.pi / 90_000)


def test_nearest_gaps_by_hand():
    circles = [(10, 10, 5), (30, 10, 5), (30, 50, 10)]  # gaps: 0-1 10, 1-2 25, 0-2 about 27.7
    assert D.nearest_gaps(circles) == pytest.approx([10, 10, 25])
    assert D.nearest_gaps([(10, 10, 5)]).size == 0
    one = D.Layout(3, 0, 1, 1, 0.1, tuple(circles))
    assert D.median_gap([one, D.Layout(0, 1, 2, 1, 0.0, ())]) == pytest.approx(10)
    assert D.median_gap([D.Layout(0, 1, 2, 1, 0.0, ())]) is None


def _fence(gap_at=None):
    """Five touching circles of radius 10 across a 100 x 100 arena at y = 50, wall to wall;
    ``gap_at``: the index of a circle left out (a 20-wide opening)."""
    return [{"x": 10.0 + 20 * i, "y": 50.0, "radius": 10.0} for i in range(5) if i != gap_at]


def test_a_fence_splits_the_starts_and_an_opening_joins_them():
    arena = P.ArenaParams(100, 100)
    fence = np.array([[o["x"], o["y"], o["radius"]] for o in _fence()])
    n, largest = D.start_regions(fence, arena, clearance=5.0, body=1.0)
    assert n == 2 and largest == pytest.approx(0.5, abs=0.02)
    doc = {"name": "fence", "arena": {"width": 100, "height": 100}, "obstacles": _fence()}
    assert load_scenario(doc)  # the scenario checks alone accept it: spawns exist on both sides
    assert "2 separate regions" in D.check_layout(doc)
    opened = np.array([[o["x"], o["y"], o["radius"]] for o in _fence(gap_at=2)])
    assert D.start_regions(opened, arena, 5.0, 1.0) == (1, 1.0)
    assert D.check_layout({**doc, "obstacles": _fence(gap_at=2)}) is None


def _box(side_gap):
    """Four circles of radius 10 in a square around (50, 50), neighbours ``side_gap`` apart surface
    to surface: the square's centre lies sqrt(2) (10 + side_gap / 2) - 10 from each surface."""
    off = 10.0 + side_gap / 2
    return [{"x": 50.0 + sx * off, "y": 50.0 + sy * off, "radius": 10.0} for sx in (-1, 1) for sy in (-1, 1)]


def test_check_layout_refuses_a_shut_pocket_that_only_a_sliver_of_spawns_reaches():
    """Gaps of 1.6 (< the disk's 2) shut the box; its centre is 5.27 from each surface, so spawns
    (5 from every surface) fit there in a patch about 0.5 across, too small for the old 1-unit
    spawn grid; gaps of 2.6 (> 2 plus a half-unit cell) open it."""
    shut = {"name": "pocket", "arena": {"width": 100, "height": 100}, "obstacles": _box(1.6)}
    assert math.sqrt(2) * 10.8 - 10 > 5.0  # the centre is a valid spawn
    assert load_scenario(shut)  # the scenario checks alone accept it
    why = D.check_layout(shut)
    assert why is not None and "2 separate regions" in why
    n, largest = D.start_regions(np.array([[o["x"], o["y"], o["radius"]] for o in _box(1.6)]),
                                 P.ArenaParams(100, 100), 5.0, 1.0)
    assert n == 2 and 0.99 < largest < 1.0  # the pocket's spawns: a small share
    assert D.check_layout({**shut, "obstacles": _box(2.6)}) is None


def test_check_layout_names_a_failed_scenario_check():
    doc = {"name": "out", "arena": {"width": 100, "height": 100}, "obstacles": [{"x": 5, "y": 50, "radius": 10}]}
    assert D.check_layout(doc).startswith("scenario check: obstacles[0]")


def test_suite_is_deterministic_and_every_map_passes_the_checks(small_suite):
    again = D.build_suite(SMALL)
    assert again == small_suite
    counts = [level[0].count for level in small_suite.levels]
    assert counts == D.level_counts(small_suite.max_count, SMALL.levels) and counts[0] == 0
    lo, hi = SMALL.seed_range
    for level in small_suite.levels:
        assert [x.slot for x in level] == list(range(SMALL.layouts))
        for x in level:
            doc = D.layout_doc(x.obstacles, SMALL, x.count, x.seed)
            sc = load_scenario(doc)  # raises on any failed scenario check
            assert D.check_layout(doc) is None
            obs = obstacles_array(sc)
            assert len(obs) == x.count and lo <= x.seed <= hi
            assert x.seed == SMALL.seeds(x.slot)[x.tries - 1]
            assert np.array_equal(obs, D.draw(SMALL, x.count, x.seed))  # the generator's draw of that seed
            assert x.density == pytest.approx(float(np.sum(np.pi * obs[:, 2] ** 2)) / 120 ** 2)
            centres = np.hypot(obs[:, None, 0] - obs[None, :, 0], obs[:, None, 1] - obs[None, :, 1])
            gaps = centres - obs[:, None, 2] - obs[None, :, 2]
            assert np.all(gaps[~np.eye(len(obs), dtype=bool)] >= 0)  # no overlap: the fraction is exact
    other = D.build_suite(D.SuiteSpec(**{**SMALL.__dict__, "layout_seed": 20_000}))
    assert other.levels[1][0].obstacles != small_suite.levels[1][0].obstacles


def test_the_top_density_is_the_feasibility_boundary(small_suite):
    top = small_suite.max_count
    assert small_suite.levels[-1][0].count == top
    for count in range(top + 1):  # every count up to the top: each slot has a feasible draw
        assert all(D.draw_layout(SMALL, count, slot)[0] is not None for slot in range(SMALL.layouts))

    def feasible(count, seed):
        try:
            obs = D.draw(SMALL, count, seed)
        except ScenarioError:
            return False
        return D.check_layout(D.layout_doc(obs, SMALL, count, seed)) is None

    # a notch denser: some slot has no draw that passes
    dead = [slot for slot in range(SMALL.layouts) if not any(feasible(top + 1, s) for s in SMALL.seeds(slot))]
    assert dead and f"at {top + 1} circles, layout slot {dead[0]}" in small_suite.boundary


def test_a_refused_draw_is_redrawn_from_the_next_seed(monkeypatch):
    first = SMALL.seeds(1)[0]
    real = D.check_layout
    monkeypatch.setattr(D, "check_layout", lambda doc: "refused" if doc["name"].endswith(f"s{first}") else real(doc))
    layout, _ = D.draw_layout(SMALL, 3, 1)
    assert (layout.seed, layout.tries, layout.rejected) == (first + 1, 2, ("refused",))
    monkeypatch.setattr(D, "check_layout", lambda doc: "refused")
    layout, why = D.draw_layout(SMALL, 3, 1)
    assert layout is None and why == f"seed {SMALL.seeds(1)[-1]}: refused"


def test_max_count_stops_the_scan_and_bad_specs_fail():
    suite = D.build_suite(D.SuiteSpec(**{**SMALL.__dict__, "max_count": 4}))
    assert suite.max_count == 4 and "--max-count" in suite.boundary
    assert [lv[0].count for lv in suite.levels] == [0, 2, 4]
    with pytest.raises(ValueError, match="--layouts"):
        D.SuiteSpec(layouts=0)
    with pytest.raises(ValueError, match="--radius-min"):
        D.SuiteSpec(radius_min=30, radius_max=20)


def test_t_quantiles_against_tables():
    assert E.t975(1) == pytest.approx(12.706, abs=1e-3)
    assert E.t975(4) == pytest.approx(2.776, abs=1e-3)
    assert E.t975(40) == pytest.approx(2.021, abs=1e-3)  # the expansion, beyond the table
    assert E.t975(120) == pytest.approx(1.980, abs=1e-3)
    assert E.t975(31) < E.t975(30)


def test_t_interval_by_hand():
    mean, lo, hi = E.t_interval([0.2, 0.4, 0.6, 0.8])
    s = math.sqrt((0.3 ** 2 + 0.1 ** 2 + 0.1 ** 2 + 0.3 ** 2) / 3)
    half = 3.182 * s / 2  # t(0.975, 3) = 3.182
    assert mean == pytest.approx(0.5)
    assert (lo, hi) == (pytest.approx(0.5 - half, abs=1e-3), pytest.approx(0.5 + half, abs=1e-3))
    assert E.t_interval([0.9, 1.0, 1.0])[2] == 1.0  # clipped to [0, 1]
    assert E.t_interval([0.0, 0.0])[1:] == (0.0, 0.0)
    assert E.t_interval([0.3]) == (0.3, 0.3, 0.3)


def test_aggregate_is_over_layouts():
    def row(model, level, slot, success, density):
        return {"model": model, "level": level, "count": 5 * level, "slot": slot, "density": density,
                "episodes": 10, "success": success, "collision": 1 - success, "out_of_bounds": 0.0, "timeout": 0.0}

    results = [row("a", 0, 0, 1.0, 0.0), row("a", 0, 1, 1.0, 0.0), row("a", 1, 0, 0.5, 0.1),
               row("a", 1, 1, 0.7, 0.2), row("a", 1, 2, 0.6, 0.3), row("b", 1, 0, 0.2, 0.1), row("b", 1, 1, 0.9, 0.2)]
    rows = E.aggregate(results)
    assert [(r["model"], r["level"]) for r in rows] == [("a", 0), ("a", 1), ("b", 1)]
    a1 = rows[1]
    assert a1["density"] == pytest.approx(0.2) and a1["episodes"] == 30 and a1["layouts"] == 3
    half = 4.303 * 0.1 / math.sqrt(3)  # s of (0.5, 0.7, 0.6) = 0.1, t(0.975, 2) = 4.303
    assert a1["success"]["mean"] == pytest.approx(0.6)
    assert (a1["success"]["lo"], a1["success"]["hi"]) == (pytest.approx(0.6 - half, abs=1e-3),
                                                          pytest.approx(0.6 + half, abs=1e-3))
    assert a1["collision"]["mean"] == pytest.approx(0.4)
    assert rows[0]["success"] == {"mean": 1.0, "lo": 1.0, "hi": 1.0}
    assert rows[2]["success"]["lo"] == 0.0 and rows[2]["success"]["hi"] == 1.0  # 0.55 +- 4.4: clipped


def test_episode_seeds_differ_per_slot():
    assert list(E.episode_seeds(0, 3)) == [12345, 12346, 12347]
    assert list(E.episode_seeds(2, 2, first=7)) == [200_007, 200_008]


def test_a_layouts_tracking_rate_by_hand():
    new = {"episodes": 50, "success": 0.5, "tracking": 0.9, "collision": 0.04, "out_of_bounds": 0.06,
           "outcomes": {"captured": 25, "collision": 2, "out_of_bounds": 3, "timeout": 20}}
    assert E.layout_rate(new, "tracking") == 0.9
    old = {k: v for k, v in new.items() if k != "tracking"}
    assert E.layout_rate(old, "tracking") == pytest.approx(1 - 5 / 50)  # from the counts
    no_counts = {k: v for k, v in old.items() if k != "outcomes"}
    assert E.layout_rate(no_counts, "tracking") == pytest.approx(0.9)
    assert E.RATES[:2] == ("success", "tracking")


def test_the_suite_slot_whose_first_66_circle_draw_holds_a_shut_pocket_takes_its_next_draw():
    """Seed 10010 (slot 1's first draw) at 66 circles: a pocket at the top-left corner that the
    planner's free space shuts (tests/test_planner.py); the slot must go on to a later seed."""
    spec = D.SuiteSpec()
    assert spec.seeds(1)[0] == 10010
    layout, _ = D.draw_layout(spec, 66, 1)
    assert layout is not None and layout.seed > 10010
    assert layout.rejected and "separate regions" in layout.rejected[0]
