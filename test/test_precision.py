"""The offline path in bfloat16 (``precision``): scores close to float32's on the shipped model
and a shipped bag, a known critic, bfloat16 weights that follow the model's, bad names
refused. No ROS."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from gr_drl_ros import paths
from gr_drl_ros.core.measures import PRECISIONS, score_batch
from gr_drl_ros.core.recognizer import RecognizerConfig
from gr_drl_ros.core.state import StateSpec, cmd_to_action
from gr_drl_ros.core.td3 import TD3, TD3Config, load_policy
from gr_drl_ros.evaluation import bag as bag_eval
from gr_drl_ros.paths import SOURCE_ROOT
from test_measures import GOALS, handmade, q_known

BAG = SOURCE_ROOT / "bags" / "static_G3"


@pytest.fixture(scope="module")
def shipped():
    return load_policy(paths.default_model())


@pytest.fixture(scope="module")
def bag_data():
    return bag_eval.read_bag_data(BAG)


@pytest.mark.parametrize("measure", ["maxutil", "likelihood", "advantage", "boltzmann+progress_facing"])
def test_bfloat16_posteriors_are_close_to_float32s(shipped, bag_data, measure):
    goals, ids = bag_eval.node_goals(None, bag_data)
    cfg = RecognizerConfig(measure=measure)
    ev = {p: bag_eval.evaluate_data(bag_data, shipped, cfg, world_goals=goals, world_ids=ids, precision=p)
          for p in PRECISIONS}
    a, b = (np.array(ev[p].posteriors) for p in PRECISIONS)
    sa, sb = (np.array(ev[p].scores) for p in PRECISIONS)
    assert not np.array_equal(sa, sb)  # the bfloat16 layers did run
    assert np.abs(a - b).max() < 0.02
    assert ev["bfloat16"].final_id == ev["float32"].final_id


def test_bfloat16_q_of_a_known_critic_is_within_its_rounding():
    policy = handmade()
    poses = np.array([[0.0, 0.0, 0.0], [1.0, 0.5, 1.0], [-2.0, 1.0, -2.5]])
    cmds = np.array([[0.2, 0.0], [0.1, 0.3], [0.0, -0.5]])
    scans = np.full((3, policy.spec.beams), 3.0)
    prev = np.zeros((3, 2))
    a_v = cmd_to_action(cmds, policy.spec)[:, 0]
    want = np.array([[q_known(p, g, v) for g in GOALS] for p, v in zip(poses, a_v)])
    got = score_batch(policy, scans, poses, prev, cmds, GOALS, "maxutil", precision="bfloat16")
    # Q about 60: bfloat16 keeps 8 significant bits, so each rounding is within 0.4 %
    assert np.abs(got - want).max() < 0.01 * np.abs(want).max()
    assert np.abs(score_batch(policy, scans, poses, prev, cmds, GOALS, "maxutil") - want).max() < 1e-4


def test_bfloat16_weights_follow_a_change_of_the_model(tmp_path):
    path = tmp_path / "m.pt"
    TD3(StateSpec(), TD3Config(hidden1=32, hidden2=24), seed=3).save(path)
    policy = load_policy(path)
    rng = np.random.default_rng(0)
    scans = rng.uniform(0.5, 5.0, (40, policy.spec.beams))
    poses = rng.uniform(-2, 2, (40, 3))
    prev, cmds = rng.uniform(-0.3, 0.3, (40, 2)), rng.uniform(-0.3, 0.3, (40, 2))
    goals = np.array([[3.0, 0.0], [0.0, 3.0]])

    def both():
        return [score_batch(policy, scans, poses, prev, cmds, goals, "maxutil", precision=p) for p in PRECISIONS]

    before32, before16 = both()
    with torch.no_grad():
        policy.critic.c1.weight.mul_(3.0)
        policy.critic.s2.bias.add_(0.5)
    after32, after16 = both()
    assert not np.allclose(before32, after32)
    scale = np.abs(after32).max()
    assert np.abs(after16 - after32).max() < 0.02 * scale
    assert np.abs(before16 - after32).max() > 0.05 * scale  # not the stale bfloat16 copy


def test_unknown_precision_is_refused_by_name(shipped, bag_data, capsys):
    with pytest.raises(ValueError, match="precision 'float16'"):
        score_batch(shipped, np.full((1, shipped.spec.beams), 2.0), np.zeros((1, 3)), np.zeros((1, 2)),
                    np.zeros((1, 2)), np.array([[1.0, 1.0]]), precision="float16")
    with pytest.raises(SystemExit) as e:
        bag_eval.main([str(BAG), "--precision", "float16"])
    assert e.value.code == 2 and "float16" in capsys.readouterr().err


def test_evaluate_bag_reports_its_precision(capsys):
    assert bag_eval.main([str(BAG), "--precision", "bfloat16", "--json"]) == 0
    res = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert res["precision"] == "bfloat16" and res["final"] == res["true_goal"] == "G3"
