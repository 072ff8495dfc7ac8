"""The critic refit (gr_drl_ros.training.critic_refit): relabelled rewards and terminals by hand,
and a short refit of the shipped model end to end (the checkpoint loads, keeps the actor,
changes the critic and says what it was fitted on)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import torch

from gr_drl_ros import paths
from gr_drl_ros.core.state import StateSpec
from gr_drl_ros.core.td3 import load_policy
from gr_drl_ros.training.critic_refit import Drive, RefitConfig, drive_episode, label, refit
from gr_drl_ros.training.nav_env import RewardConfig
from sim_bridge.world_family import VALIDATION_SEED0

SPEC = StateSpec()


def straight_drive(steps: int, collided: bool = False) -> Drive:
    """Full speed along +x from the origin, 0.05 m a step, far from everything (clearance 3 m)."""
    x = 0.05 * np.arange(steps + 1)
    poses = np.stack([x, np.zeros_like(x), np.zeros_like(x)], -1)
    return Drive("hand", poses, np.ones((steps + 1, SPEC.sectors), np.float32), np.full(steps + 1, 3.0),
                 np.tile([0.5, 0.0], (steps, 1)), collided,
                 np.array([[0.72, 0.0], [-5.0, 0.0]]), goal_tolerance=0.3, dt=0.1)


def test_label_gives_the_training_reward_for_every_goal():
    rc = RewardConfig()
    t = label(straight_drive(3), SPEC, rc, gamma=0.99)
    # three steps x two goals, none reached (the first goal is 0.57 m away at the end)
    assert len(t) == 6
    own = t.own_goal
    # towards goal 0: progress 0.05 m / (v_max dt = 0.05 m) = 1, plus speed 0.1; away from goal 1: -1 + 0.1
    assert np.allclose(t.r[own], 1.1) and np.allclose(t.r[~own], -0.9)
    assert np.all(t.not_done == 1.0)
    # a drive cut off before its end has no complete return
    assert np.all(np.isnan(t.ret[own]))


def test_reaching_a_goal_ends_it_and_a_collision_ends_every_goal():
    rc = RewardConfig()
    t = label(straight_drive(9), SPEC, rc, gamma=0.9)
    own = t.own_goal
    # goal 0 at x = 0.72: x = 0.45 after step 9 is within 0.3 m -> terminal with r_goal
    assert own.sum() == 9
    r0, nd0 = t.r[own], t.not_done[own]
    assert r0[-1] == rc.r_goal and nd0[-1] == 0.0 and np.all(nd0[:-1] == 1.0)
    # its discounted return: the goal reward, then 1.1 a step before it
    want = rc.r_goal
    for k in range(len(r0) - 2, -1, -1):
        want = 1.1 + 0.9 * want
    assert math.isclose(float(t.ret[own][0]), want, rel_tol=1e-5)
    crash = label(straight_drive(4, collided=True), SPEC, rc, gamma=0.9)
    last = crash.r.reshape(4, 2)[-1]
    assert np.all(last == rc.r_coll) and np.all(crash.not_done.reshape(4, 2)[-1] == 0.0)


def test_bad_settings_are_refused_by_name():
    for kw, word in (({"target": "max"}, "target"), ({"expectile": 1.0}, "expectile"), ({"holdout": 1.0}, "holdout"),
                     ({"noise": float("nan")}, "noise"), ({"agents": ()}, "agents")):
        with pytest.raises(ValueError, match=word):
            RefitConfig(**kw)


def test_only_training_layouts_are_driven():
    with pytest.raises(ValueError, match="not a training seed"):
        drive_episode(str(paths.default_model()), "planner", VALIDATION_SEED0 + 3, 0, RefitConfig())


@pytest.mark.parametrize("target", ["actor", "expectile"])
def test_short_refit_of_the_shipped_model(tmp_path, target):
    out = tmp_path / "refit.pt"
    cfg = RefitConfig(episodes=3, updates=300, batch=64, agents=("planner", "self"), holdout=0.34, target=target)
    report = refit(str(paths.default_model()), str(out), cfg)
    src, new = load_policy(paths.default_model()), load_policy(out)
    for k, v in src.actor.state_dict().items():
        assert torch.equal(v, new.actor.state_dict()[k]), k
    assert any(not torch.equal(v, new.critic.state_dict()[k]) for k, v in src.critic.state_dict().items())
    meta = new.extra["critic_refit"]
    assert meta["config"]["target"] == target
    assert meta["training_worlds"] == ["family"] and meta["source_model"] == "gr_drl_td3.pt"
    assert meta["drives"] == 3 and meta["rows_fit"] > 0 and report["rows_held_out"] > 0
    assert len(meta["td_loss_per_1000"]) == 0  # fewer than 1000 updates: no figure, none made up
    assert math.isfinite(meta["held_out_after"]["q_spread_over_grid_median"])


def test_the_shipped_critic_was_refitted_on_training_layouts_and_tuning_drivers_only():
    """models/gr_drl_td3.pt: the actor of gr_drl_td3_prerefit.pt (bit for bit), its critic refitted
    on family layouts by drivers that are none of the evaluation instances of the zoo."""
    import hashlib

    models = Path(paths.default_model()).parent
    shipped, before = load_policy(models / "gr_drl_td3.pt"), load_policy(models / "gr_drl_td3_prerefit.pt")
    for k, v in before.actor.state_dict().items():
        assert torch.equal(v, shipped.actor.state_dict()[k]), k
    meta = shipped.extra["critic_refit"]
    assert meta["source_sha256"] == hashlib.sha256((models / "gr_drl_td3_prerefit.pt").read_bytes()).hexdigest()
    assert meta["training_worlds"] == ["family"]
    evaluation_instances = {"planner", "dwa", "teleop", "td3:models/gr_drl_td3_seed1.pt"}
    agents = set(meta["config"]["agents"])
    assert agents and not agents & evaluation_instances
    assert all(a == "self" or ":" in a for a in agents)  # every zoo driver with its own parameters
