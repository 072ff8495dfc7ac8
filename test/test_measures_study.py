"""measures_study's tuning layouts: every one the study uses builds, passes the world checks and
holds its goals (a draw the world check refuses is drawn again, not a crash)."""

from __future__ import annotations

import pytest

from gr_drl_ros.evaluation.measures_study import tuning_worlds
from sim_bridge.world_config import evaluation_maps


@pytest.mark.parametrize("dynamic", [False, True])
def test_the_default_tuning_layouts_build(dynamic):
    worlds = tuning_worlds(3, dynamic)
    assert len({w.name for w in worlds}) == 3
    for w in worlds:
        assert len(w.goals) == 5 and w.start_region is not None
        assert (w.moving.count == 3) == dynamic
        assert not w.name.startswith(("test_map", "eval_")) and w.name not in evaluation_maps()
