"""tools/brake_ahead.py: the rule reads the rays nearest the heading and, braking early enough,
leaves no collision or exit to a policy that flies straight at full speed."""
import importlib.util
from pathlib import Path

import numpy as np

from uavsim.app.density.flying import Flyer
from uavsim.observation import ObservationLayout
from uavsim.scenario import load_scenario, scenario_to_dict

ROOT = Path(__file__).resolve().parents[1]


def _tool():
    spec = importlib.util.spec_from_file_location("brake_ahead", ROOT / "tools" / "brake_ahead.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_the_rule_reads_the_forward_ray_and_its_two_neighbours():
    sc = load_scenario("simple")
    start = ObservationLayout.for_scenario(sc).rays.start
    # 9 rays around: ray 5 (0-based 4) along the heading, rays 4 and 6 at -40 and +40 degrees
    assert sorted(_tool().forward_rays(sc, 3)) == [start + 3, start + 4, start + 5]
    assert list(_tool().forward_rays(sc, 1)) == [start + 4]


def test_braking_early_leaves_a_straight_flyer_no_collision_or_exit():
    tool = _tool()
    straight = Flyer("straight", "test", {}, "-", lambda sc: (lambda obs: np.tile([0.0, 1.0], (len(obs), 1))))
    doc = scenario_to_dict(load_scenario("complex-walls"))  # the lidar sees circles and walls
    seeds = range(8)
    free = tool.fly(straight, doc, seeds, brake=0.0, n_rays=3)
    braked = tool.fly(straight, doc, seeds, brake=8.0, n_rays=3)
    assert sum(free.values()) == sum(braked.values()) == 8
    assert free["collision"] + free["out_of_bounds"] >= 4  # flying straight, it mostly hits something
    assert braked["collision"] == braked["out_of_bounds"] == 0
