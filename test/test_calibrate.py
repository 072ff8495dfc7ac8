"""``evaluate calibrate``: fitting the temperature to recorded bags of the observed robot.
Hand-made fit points with known answers, then the real thing over the shipped bags with the
shipped model, checked against ``evaluate bag``'s own posteriors at the chosen temperature."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from gr_drl_ros.evaluation import bag as bag_eval

from gr_drl_ros.bags import io as bag_io

from gr_drl_ros.evaluation import calibrate

from gr_drl_ros import paths
from gr_drl_ros.core.metrics import FRACTIONS, log_loss

REPO = Path(__file__).resolve().parents[1]
GRID = np.logspace(-2, 3, 11)


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "gr_drl_ros.evaluation.cli", "calibrate", *args], cwd=REPO,
                          capture_output=True, text=True, timeout=300)


def test_a_recogniser_right_everywhere_gets_the_largest_temperature_within_tolerance():
    # the true goal (0) ahead by 20 score units at every point: the loss only falls with T
    scores = np.tile([0.0, -20.0, -20.0], (10, 1))
    fit = calibrate.fit_to_points([(scores, 0)], GRID, tolerance=0.01)
    losses = {T: ll for T, ll, _ in fit["grid"]}
    assert fit["lowest"][0] == GRID[0]
    assert losses[fit["temperature"]] <= fit["lowest"][1] + 0.01
    larger = [T for T in GRID if T > fit["temperature"]]
    assert larger and all(losses[T] > fit["lowest"][1] + 0.01 for T in larger)
    # tolerance 0: the lowest loss itself (ties, here exact zeros, go to the largest temperature)
    tight = calibrate.fit_to_points([(scores, 0)], GRID, tolerance=0.0)
    assert losses[tight["temperature"]] == fit["lowest"][1] < fit["log_loss"]
    assert all(losses[T] > fit["lowest"][1] for T in GRID if T > tight["temperature"])


def test_a_recogniser_that_is_wrong_gets_a_hot_posterior():
    # half the points favour the wrong goal by 10: a sharp posterior is punished there
    right, wrong = np.tile([0.0, -10.0], (5, 1)), np.tile([-10.0, 0.0], (5, 1))
    fit = calibrate.fit_to_points([(right, 0), (wrong, 0)], GRID, tolerance=0.0)
    assert fit["temperature"] == GRID[-1]  # the loss falls towards log 2 as the posterior flattens
    assert fit["log_loss"] == pytest.approx(np.log(2), abs=1e-3) and fit["n"] == 10


def test_calibrate_the_shipped_bags_equals_evaluate_bag_at_the_chosen_temperature():
    from gr_drl_ros.core.recognizer import RecognizerConfig
    from gr_drl_ros.core.td3 import load_policy

    bags = [REPO / "bags" / "static_G3", REPO / "bags" / "dynamic_G5"]
    r = _run(*map(str, bags), "--json", "--measure", "likelihood")
    assert r.returncode == 0, r.stderr
    fit = json.loads(r.stdout)
    assert [b["true_goal"] for b in fit["bags"]] == ["G3", "G5"]
    assert fit["measure"] == "likelihood" and fit["n"] == 2 * len(FRACTIONS)
    T = fit["temperature"]
    # independently: evaluate each bag at that temperature and take the posteriors at the fractions,
    # with one torch thread as calibrate runs (several threads sum in an order that varies under load)
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        policy = load_policy(paths.default_model())
        ps, ys = [], []
        for bag in bags:
            data = bag_eval.read_bag_data(bag)
            goals, ids = bag_eval.node_goals(None, data)
            ev = bag_eval.evaluate_data(data, policy, RecognizerConfig(measure="likelihood", temperature=T), None,
                                        goals, ids)
            rows = np.flatnonzero(ev.segment == ev.segment[-1])
            t = ev.t[rows] - ev.t[rows[0]]
            for f in FRACTIONS:
                ps.append(ev.posteriors[rows[max(0, np.searchsorted(t, f * t[-1] + 1e-9, "right") - 1)]])
                ys.append(ev.goal_ids[rows[-1]].index(ev.true_goal_id))
    finally:
        torch.set_num_threads(threads)
    assert log_loss(np.array(ps), ys) == pytest.approx(fit["log_loss"], rel=1e-6, abs=1e-9)
    # the human-readable form says what to set
    r = _run(*map(str, bags), "--score-floor", "5", "--measure", "likelihood")
    assert r.returncode == 0, r.stderr
    assert "ros2 param set /recognizer_node score_floor 5" in r.stdout
    assert "ros2 param set /recognizer_node temperature" in r.stdout and "<- chosen" in r.stdout


def test_a_bag_without_its_true_goal_is_refused_by_name(tmp_path):
    src = bag_io.open_bag(REPO / "bags" / "static_G1")
    out = tmp_path / "no_truth"
    with bag_io.BagWriter(out) as w:
        keep = [t for t in src.topics.values() if not t.name.startswith("/true_goal")]
        for t in keep:
            w.add_topic(t.name, t.msgtype, t.qos)
        for m in src.messages([t.name for t in keep]):
            w.write(m.topic, m.timestamp, m.data, m.publish_time)
    r = _run(str(REPO / "bags" / "static_G3"), str(out))
    assert r.returncode == 2
    assert f"bag '{out}'" in r.stderr and "no true goal" in r.stderr and "Traceback" not in r.stderr
    r = _run(str(tmp_path / "missing"))
    assert r.returncode == 2 and "missing" in r.stderr
    r = _run(str(REPO / "bags" / "static_G3"), "--tolerance", "-1")
    assert r.returncode == 2 and "--tolerance" in r.stderr


def test_runs_of_another_robot_call_for_a_hotter_posterior_than_the_recognisers_own():
    """On the bags of the policy the recogniser runs (the legacy policy the bags were recorded
    with, bags/README.md) the recogniser is right everywhere: the loss is lowest at the bottom of
    the grid. On bags of a robot driven by another policy it is lowest well above the default
    temperature, and lower there than at the default."""
    model = ("--model", str(REPO / "models" / "legacy" / "gr_drl_td3_preprotocol.pt"), "--forgetting", "0")
    own = json.loads(_run(*(str(REPO / "bags" / b) for b in ("static_G1", "dynamic_G2")), "--json",
                          "--measure", "likelihood", *model).stdout)
    other_bags = sorted(str(p) for p in (REPO / "bags").glob("other_agent_G*"))
    assert len(other_bags) == 5
    r = _run(*other_bags, "--json", "--measure", "likelihood", *model)
    assert r.returncode == 0, r.stderr
    other = json.loads(r.stdout)
    default_T = 10.0  # likelihood's temperature, calibrated on the shipped policy's own drives
    assert own["lowest"][0] == own["grid"][0][0]
    assert other["lowest"][0] > 2 * default_T
    at_default = min(other["grid"], key=lambda row: abs(row[0] - default_T))
    assert other["log_loss"] < at_default[1] - 0.1
