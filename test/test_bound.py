"""The informed observer's bound (gr_drl_ros.evaluation.bound): which steps of two drives
match, the figures of one trial from the matching counts, and the bound of a real planner-driven
map (the true drive is the matrix's trial; goals whose paths share a start cannot be told
apart). Non-ROS."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gr_drl_ros.core.metrics import FRACTIONS
from gr_drl_ros.evaluation import bound
from gr_drl_ros.evaluation.agents import ZooAgent
from gr_drl_ros.evaluation.trajectories import generate
from sim_bridge.world_config import load_world


def _drive(n: int, x0: float = 0.0, yaw: float = 0.0) -> dict:
    """n steps along +x at 0.1 m per step, heading ``yaw``, command (0.5, 0)."""
    pose = np.stack([x0 + 0.1 * np.arange(n), np.zeros(n), np.full(n, yaw)], axis=1)
    return {"pose": pose, "cmd": np.tile([0.5, 0.0], (n, 1))}


def test_identical_drives_match_at_every_step():
    assert bound.matching(_drive(8), _drive(8)).all()


def test_a_drive_stops_matching_where_it_parts_and_never_matches_again():
    other = _drive(8)
    other["pose"][3, 1] = 1e-9  # one step apart by a nanometre; back on the line afterwards
    assert bound.matching(_drive(8), other).tolist() == [True] * 3 + [False] * 5
    assert bound.matching(_drive(8), other, tol_xy=1e-6).all()


def test_a_different_command_parts_the_drives_even_on_the_same_poses():
    other = _drive(6)
    other["cmd"][2] = [0.5, 0.01]
    assert bound.matching(_drive(6), other).tolist() == [True, True, False, False, False, False]
    assert bound.matching(_drive(6), other, tol_cmd=0.02).all()


def test_a_drive_that_ended_earlier_stops_matching_at_its_end():
    assert bound.matching(_drive(6), _drive(4)).tolist() == [True] * 4 + [False] * 2


def test_headings_match_across_the_wrap():
    assert bound.matching(_drive(3, yaw=math.pi), _drive(3, yaw=-math.pi), tol_yaw=1e-9).all()
    assert not bound.matching(_drive(3, yaw=0.0), _drive(3, yaw=0.2), tol_yaw=0.1).any()


def test_trial_bound_is_one_over_k_and_log_k_at_the_fractions():
    # 10 steps of 0.5 s: three goals match for 4 steps, two for 3, then only the true one
    k = np.array([3] * 4 + [2] * 3 + [1] * 3)
    b = bound.trial_bound(k, 0.5)
    # fraction f reads the last step at or before f * 5 s: steps 1, 2, ..., 10 -> index f*10 - ... as metrics do
    idx = [int(np.floor(f * 10 + 1e-9)) for f in FRACTIONS]
    idx = [min(i, 9) for i in idx]
    np.testing.assert_allclose(b["accuracy"], 1.0 / k[idx])
    np.testing.assert_allclose(b["log_loss"], np.log(k[idx]))
    assert b["sure"] and b["sure_s"] == pytest.approx(3.5)
    right = np.array([False] * 4 + [True] * 6)  # the shortest matching drive is the true one from step 4 on
    np.testing.assert_allclose(bound.trial_bound(k, 0.5, right)["accuracy_first"], right[idx].astype(float))
    never = bound.trial_bound(np.full(4, 2), 0.5)
    assert not never["sure"] and never["sure_s"] == pytest.approx(2.0)
    s = bound.summarise([b, never])
    assert s["online_accuracy"] == pytest.approx((np.mean(1.0 / k[idx]) + 0.5) / 2)
    assert s["sure_rate"] == 0.5 and s["n"] == 2
    assert "online_accuracy_first" not in s  # only where every trial has the rule


def test_trial_figures_count_the_matching_goals_and_name_the_shortest_drive():
    true = _drive(10)
    shorter = _drive(6)
    shorter["pose"][4:, 1] = 0.05  # parts from the true drive at step 4, and ends sooner
    other = _drive(10, yaw=0.3)  # parts at once
    f = bound.trial_figures(1, [shorter, true, other], 0.5)
    idx = [min(int(np.floor(x * 10 + 1e-9)), 9) for x in FRACTIONS]
    k = np.array([2] * 4 + [1] * 6)
    np.testing.assert_allclose(f["accuracy"], 1.0 / k[idx])
    # while the shorter drive still matches, the rule names it (wrong); after it parts, the truth
    np.testing.assert_allclose(f["accuracy_first"], (np.arange(10) >= 4)[idx].astype(float))
    assert f["sure_s"] == pytest.approx(2.0)
    # the shortest matching drive is the true one: right from the start
    assert bound.trial_figures(0, [shorter, true, other], 0.5)["accuracy_first"].min() == 1.0


def test_planner_bound_on_the_corridor_map():
    """The true drives are the matrix's trials, bit for bit; on the corridor (a goal pair 0.8 m
    apart) some goals cannot be told apart early, so the bound is below 1 but above chance."""
    world = load_world("eval_corridor")
    agent = ZooAgent("planner")
    true, drives = bound.rollouts(world, agent, 3, 0, 500)
    ts = generate(world, world.goals, agent, 3, seed0=0, max_steps=500, workers=1)
    for i in range(3):
        np.testing.assert_array_equal(drives[i][int(true[i])]["pose"], ts.trial(i)["pose"])
        assert int(ts.true_goal[i]) == int(true[i])
    s = bound.world_bound(world, agent, 3)
    G = len(world.goals)
    assert 1.0 / G < s["online_accuracy"] < 1.0
    assert s["log_loss_online"] > 0.0 and s["reached"] == 1.0
    assert len(s["accuracy_vs_fraction"]) == len(FRACTIONS)
    assert s["accuracy_vs_fraction"][-1] == 1.0  # at the goal every other drive has parted



def test_cli_refuses_bad_input(capsys):
    assert bound.main(["--trials", "0"]) == 2
    assert "--trials" in capsys.readouterr().err
    assert bound.main(["--agent", "nope", "--trials", "1"]) == 2
    assert "nope" in capsys.readouterr().err
    assert bound.main(["--tol-xy", "-1"]) == 2


def test_the_bound_beside_a_matrix_takes_the_same_agents_and_maps(tmp_path, capsys):
    cell = {"online accuracy": 0, "online acc": 0.5, "acc @50 %": 0.4, "log loss": 0.9, "recognition s": 6.0}
    matrix = {"cells": {r: {"planner": {"m1": cell, "m1_dynamic": dict(cell, **{"online acc": 0.3})}}
                        for r in ("default", "cost_fmm")}}
    s = {"online_accuracy": 0.8, "accuracy_at_50": 0.7, "log_loss_online": 0.2, "online_accuracy_first": 0.85,
         "accuracy_at_50_first": 0.75, "sure_s": 4.25}
    results = {"planner": {"m1": s, "m1_dynamic": s, "m2": s}, "dwa": {"m1": s}}
    table = bound.render_beside(results, matrix).splitlines()
    assert len(table) == 4  # header, rule, planner static (m1 only: m2 is not in the matrix), planner dynamic
    assert ("| planner | 1 static | 0.80 / 0.85 / 0.50 / 0.50 | 0.70 / 0.75 / 0.40 / 0.40 | 0.20 / 0.90 / 0.90 | "
            "4.2 / 6.0 / 6.0 |") in table
    assert "| planner | 1 dynamic | 0.80 / 0.85 / 0.30 / 0.30 |" in table[3]
    bad = tmp_path / "matrix.json"
    bad.write_text("{}")
    assert bound.main(["--matrix", str(bad), "--trials", "1"]) == 2
    assert "not a matrix.json" in capsys.readouterr().err


def test_fraction_curves_put_the_observer_beside_the_matrix_sweeps(tmp_path):
    import json

    n = len(FRACTIONS)
    maps = {m: {"accuracy_vs_fraction": [0.5] * n, "accuracy_vs_fraction_first": [0.75] * n} for m in ("m1", "m2")}
    sweep = {m: {"sampling-100": {r: {"accuracy_vs_fraction": [v] * n}
                                  for r, v in (("default", 0.25 if m == "m1" else 0.75), ("cost_fmm", 0.1))}}
             for m in ("m1", "m2")}
    (tmp_path / "planner").mkdir()
    (tmp_path / "planner" / "sweep.json").write_text(json.dumps({"results": sweep}))
    curves = bound.fraction_curves({"planner": maps}, tmp_path)["planner"]
    assert list(curves) == ["1/k", "shortest drive", "default", "cost_fmm"]  # no heading in this matrix
    np.testing.assert_allclose(curves["default"], 0.5)  # mean over the two maps
    table = bound.render_fractions({"planner": curves}).splitlines()
    assert table[2] == "| planner | 1/k | " + " | ".join(["0.50"] * n) + " |"
    png = bound.plot_beside({"planner": maps}, tmp_path, tmp_path / "out" / "bound.png")
    assert png.is_file() and png.stat().st_size > 1000
