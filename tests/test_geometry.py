"""uavsim.geometry: angle wrapping, the obstacle array in all its input forms, the line of sight."""
from __future__ import annotations

import math

import numpy as np
import pytest

from uavsim.geometry import TWO_PI, line_of_sight, obstacles_array, wrap_pi
from uavsim.params import Obstacle
from uavsim.scenario import load_scenario


def test_wrap_pi_lands_in_minus_pi_to_pi():
    for a in np.linspace(-20, 20, 4001).tolist() + [math.pi, -math.pi, 0.0, TWO_PI]:
        w = wrap_pi(a)
        assert -math.pi <= w < math.pi
        assert math.isclose(math.cos(w), math.cos(a), abs_tol=1e-9) and math.isclose(math.sin(w), math.sin(a), abs_tol=1e-9)
    assert wrap_pi(math.pi) == -math.pi and TWO_PI == 2 * math.pi


def test_obstacles_array_accepts_arrays_lists_obstacles_and_scenarios():
    rows = [(10.0, 20.0, 3.0), (40.0, 50.0, 1.5)]
    sc = load_scenario("simple", obstacles=rows)
    for given in (np.array(rows), rows, [Obstacle(*r) for r in rows], sc, np.array(rows).ravel()):
        arr = obstacles_array(given)
        assert arr.dtype == np.float64 and arr.shape == (2, 3) and arr.tolist() == [list(r) for r in rows]
        assert not arr.flags.writeable
    assert obstacles_array([]).shape == (0, 3) and obstacles_array(np.zeros((0, 3))).shape == (0, 3)
    source = np.array(rows)
    arr = obstacles_array(source)
    source[0, 0] = -1.0
    assert arr[0, 0] == 10.0  # a copy, not a view


def test_line_of_sight():
    s = line_of_sight(0.0, 0.0, 0.0, 3.0, 4.0)
    assert s.distance == 5.0 and s.beta == math.atan2(4.0, 3.0) and s.alpha == pytest.approx(s.beta)
    s = line_of_sight(1.0, 1.0, 3 * math.pi / 2, 0.0, 1.0)  # heading down, evader to the left: turn right
    assert s.alpha == pytest.approx(-math.pi / 2)
    assert line_of_sight(1.0, 1.0, math.pi / 2 - 0.1, 1.0, 2.0).alpha == pytest.approx(0.1)
