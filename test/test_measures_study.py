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


def test_the_default_beats_the_cost_baseline_on_planner_drives(tmp_path):
    """A regression guard, not the benchmark: the node's default measure and settings
    (RecognizerConfig(), map-free) against the fast-marching cost baseline (with the map) on
    eight seeded planner drives in each of two held-out layouts, by online accuracy (which no
    temperature changes). The full comparison is docs/critic_study.md, "Round 2"."""
    import torch

    from gr_drl_ros import paths
    from gr_drl_ros.core.recognizer import RecognizerConfig
    from gr_drl_ros.core.td3 import load_policy
    from gr_drl_ros.evaluation import measures_study as ms
    from gr_drl_ros.evaluation.agents import ZooAgent
    from sim_bridge.world_config import load_world

    torch.set_num_threads(1)
    policy, cfg = load_policy(paths.default_model()), RecognizerConfig()
    ours, baseline = [], []
    for name in ("eval_clutter", "eval_rooms"):
        world = load_world(name)
        ts = ms.trajectory_sets(ZooAgent("planner", str(policy.path)), None, [world], 8, 0, tmp_path)[0]
        assert ts.event_counts().get("goal", 0) == 8  # the planner reaches every goal
        ours.append(ms.summary(ms.running_parts(policy, ts, cfg.measure, cfg.beta), cfg.temperature,
                               cfg.progress_weight, False)["online_accuracy"])
        baseline.append(ms.summary(ms.cost_parts(world, ts), 1.0, 1.0, True)["online_accuracy"])
    assert sum(ours) > sum(baseline), (ours, baseline)


def test_a_candidate_names_its_action_grid():
    from gr_drl_ros.evaluation.measures_study import parse_candidate

    assert parse_candidate("boltzmann+progress_facing") == ("boltzmann+progress_facing", 2)  # the default grid
    assert parse_candidate("boltzmann@5") == ("boltzmann", 5)
    for bad in ("boltzmann@1", "boltzmann@x", "likelihood@5", "nosuch", "fmm@3"):
        with pytest.raises(ValueError, match="candidate"):
            parse_candidate(bad)
