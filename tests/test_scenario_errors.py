"""ScenarioError crossing process bounds: Ray Tune and multiprocessing copy a failed trial's error."""
from __future__ import annotations

import copy
import pickle

import pytest

from uavsim.scenario import ScenarioError


@pytest.mark.parametrize("clone", [copy.copy, lambda e: pickle.loads(pickle.dumps(e))])
def test_scenario_error_survives_copy_and_pickle(clone):
    """Ray Tune copies a trial's exception to report it; the copy must keep its three parts."""
    err = ScenarioError("maps/a.json", "obstacles[3]", "radius must be > 0")
    back = clone(err)
    assert (back.source, back.path, back.problem, str(back)) == (err.source, err.path, err.problem, str(err))
