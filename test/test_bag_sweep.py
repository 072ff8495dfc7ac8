"""``evaluate sweep --bags`` (gr_drl_ros/evaluation/bag_sweep.py): the shipped recordings of another
robot scored through the sweep's conditions, recognisers and metrics, one trial per bag; a bag
without a true goal is skipped with its reason; the posteriors are those of ``evaluate bag``."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from gr_drl_ros import paths
from gr_drl_ros.bags import io as bag_io

BAGS = paths.SOURCE_ROOT / "bags"
T_LIKELIHOOD = 50.0


def _without_true_goal(src: Path, dst: Path) -> None:
    bag = bag_io.open_bag(src)
    with bag_io.BagWriter(dst) as w:
        for t in bag.topics.values():
            if t.count and not t.name.startswith("/true_goal"):
                w.add_topic(t.name, t.msgtype, t.qos)
        for m in bag.messages():
            if not m.topic.startswith("/true_goal"):
                w.write(m.topic, m.timestamp, m.data, m.publish_time)


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    from gr_drl_ros.evaluation.cli import main

    root = tmp_path_factory.mktemp("bagsweep")
    runs = root / "runs"
    runs.mkdir()
    for name in ("other_agent_G1", "other_agent_G4"):
        shutil.copytree(BAGS / name, runs / name)
    _without_true_goal(BAGS / "other_agent_G2", runs / "unlabelled")
    (runs / "notes.txt").write_text("not a bag")  # ignored: neither a bag nor a directory of bags
    out = root / "out"
    rc = main(["sweep", "--bags", str(runs), "--world", "test_map_dynamic", "--conditions", "sampling-100,sampling-30",
               "--recognizers", "likelihood,cost", "--temperature", f"likelihood={T_LIKELIHOOD}",
               "--temperature", "cost=1.0", "--out", str(out), "--workers", "1", "--no-plots", "--quiet"])
    assert rc == 0
    return out, json.loads((out / "sweep.json").read_text())


def test_bags_are_the_trials(swept):
    out, doc = swept
    assert doc["trials"] == 2
    assert [b["true_goal"] for b in doc["bags"]["taken"]] == ["G1", "G4"]
    (skip,) = doc["bags"]["skipped"]
    assert skip["bag"].endswith("unlabelled") and "true goal" in skip["reason"]
    res = doc["results"]["test_map_dynamic"]
    assert list(res) == ["sampling-100", "sampling-30"]
    for cond in res.values():
        assert set(cond) == {"likelihood", "cost"} and cond["likelihood"]["n"] == 2
    assert "recorded bags" in (out / "tables.md").read_text()


def test_posteriors_are_those_of_evaluate_bag(swept):
    """The clean condition's metrics come from the posteriors ``evaluate bag`` gives."""
    from gr_drl_ros.core.metrics import Trace, summarise
    from gr_drl_ros.core.recognizer import fitted_config
    from gr_drl_ros.core.td3 import load_policy
    from gr_drl_ros.evaluation import bag as bag_eval
    from gr_drl_ros.evaluation.trajectories import TrajectorySet
    from sim_bridge.world_config import load_world

    out, doc = swept
    trials = TrajectorySet.load(out / "bag_trials.npz")
    w = load_world("test_map_dynamic")
    goals, ids = np.array([[g.x, g.y] for g in w.goals]), [g.name for g in w.goals]
    policy = load_policy(paths.default_model())
    traces = []
    for i, name in enumerate(("other_agent_G1", "other_agent_G4")):
        ev = bag_eval.evaluate_data(bag_eval.read_bag_data(BAGS / name), policy,
                                    fitted_config("likelihood", temperature=T_LIKELIHOOD), None, goals, ids)
        post = np.array(ev.posteriors)
        assert len(post) == trials.offsets[i + 1] - trials.offsets[i]
        traces.append(Trace(ev.t - ev.t[0], post, ids.index(ev.true_goal_id), trials.duration(i)))
    want = summarise(traces)
    got = doc["results"]["test_map_dynamic"]["sampling-100"]["likelihood"]
    for key in ("top1", "online_accuracy", "log_loss_online", "recognition_times"):
        assert got[key] == pytest.approx(want[key], abs=1e-9), key


def test_refusals_name_the_problem(tmp_path, capsys):
    from gr_drl_ros.evaluation.cli import main

    assert main(["sweep", "--bags", str(BAGS / "other_agent_G1"), "--out", str(tmp_path)]) == 2
    assert "--world" in capsys.readouterr().err  # two default worlds: which map?
    assert main(["sweep", "--bags", str(tmp_path / "nowhere"), "--world", "test_map", "--out", str(tmp_path)]) == 2
    assert "no such file" in capsys.readouterr().err
    (tmp_path / "empty").mkdir()
    assert main(["sweep", "--bags", str(tmp_path / "empty"), "--world", "test_map", "--out", str(tmp_path)]) == 2
    assert "neither a bag" in capsys.readouterr().err
