"""Metrics on hand-made predictions with known answers (gr_drl_ros.core.metrics)."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

from gr_drl_ros.core import metrics as M


def test_top1_confusion_and_macro_prf_known_case():
    # 3 goals; true 0,0,1,1,2,2; predicted 0,1,1,1,0,2
    y = [0, 0, 1, 1, 2, 2]
    p = [0, 1, 1, 1, 0, 2]
    assert M.top1_accuracy(y, p) == pytest.approx(4 / 6)
    c = M.confusion_matrix(y, p, 3)
    assert c.tolist() == [[1, 1, 0], [0, 2, 0], [1, 0, 1]]
    prec, rec, f1 = M.macro_prf(y, p, 3)
    # per goal: precision 1/2, 2/3, 1/1; recall 1/2, 2/2, 1/2
    assert prec == pytest.approx((0.5 + 2 / 3 + 1.0) / 3)
    assert rec == pytest.approx((0.5 + 1.0 + 0.5) / 3)
    f1s = [2 * a * b / (a + b) for a, b in ((0.5, 0.5), (2 / 3, 1.0), (1.0, 0.5))]
    assert f1 == pytest.approx(sum(f1s) / 3)


def test_never_predicted_goal_counts_zero_precision():
    prec, rec, f1 = M.macro_prf([0, 1], [0, 0], 2)
    assert prec == pytest.approx((0.5 + 0.0) / 2)
    assert rec == pytest.approx((1.0 + 0.0) / 2)
    assert f1 == pytest.approx((2 * 0.5 * 1 / 1.5 + 0) / 2)


@pytest.mark.parametrize("n_goals", [2, 5, 7])
def test_one_vs_rest_accuracy_equals_relation_to_top1(n_goals):
    rng = np.random.default_rng(n_goals)
    y = rng.integers(0, n_goals, 200)
    p = np.where(rng.random(200) < 0.8, y, rng.integers(0, n_goals, 200))
    top1 = M.top1_accuracy(y, p)
    assert M.one_vs_rest_accuracy(y, p, n_goals) == pytest.approx(M.paper_acc_from_top1(top1, n_goals))
    assert M.top1_from_paper_acc(M.paper_acc_from_top1(top1, n_goals), n_goals) == pytest.approx(top1)


def test_paper_numbers_follow_the_relation():
    # design section 5: the paper's 0.89 top-1 (its prec) gives its 0.956 -> 0.96 acc for 5 goals
    assert M.paper_acc_from_top1(0.89, 5) == pytest.approx(0.956)
    assert M.top1_from_paper_acc(0.94, 5) == pytest.approx(0.85)
    assert M.one_vs_rest_accuracy([0, 1, 2, 3, 4], [0, 1, 2, 3, 4], 5) == 1.0


def test_label_validation():
    with pytest.raises(ValueError, match="outside 0..2"):
        M.confusion_matrix([0, 3], [0, 1], 3)
    with pytest.raises(ValueError, match="2 labels"):
        M.top1_accuracy([0, 1], [0])


def _trace(preds, true, times=None, G=3, duration=None):
    preds = list(preds)
    times = np.arange(len(preds), dtype=float) if times is None else np.asarray(times, float)
    P = np.full((len(preds), G), 0.1 / (G - 1))
    P[np.arange(len(preds)), preds] = 0.9
    return M.Trace(times, P, true, duration if duration is not None else float(len(preds)))


def test_recognition_time_needs_three_consecutive_correct_updates():
    # correct at updates 1, 2 (broken at 3), then 4, 5, 6 -> recognised at update 6 (t = 6 s)
    tr = _trace([2, 0, 0, 1, 0, 0, 0, 0], true=0, duration=10.0)
    t, f = M.recognition_time(tr)
    assert t == 6.0 and f == pytest.approx(0.6)
    # only two in a row: never recognised
    t, f = M.recognition_time(_trace([0, 0, 1, 0, 0], true=0))
    assert math.isnan(t) and math.isnan(f)
    # the consecutive count is about observer updates, not seconds (sparse updates)
    tr = _trace([0, 0, 0], true=0, times=[0.0, 2.0, 4.0], duration=8.0)
    assert M.recognition_time(tr) == (4.0, 0.5)


def test_convergence_point():
    tr = _trace([1, 0, 1, 0, 0, 0], true=0, duration=6.0)
    assert M.convergence_point(tr) == (3.0, 0.5)
    assert M.convergence_point(_trace([0, 0, 1], true=0)) != M.convergence_point(_trace([0, 0, 0], true=0))
    t, _ = M.convergence_point(_trace([0, 0, 1], true=0))
    assert math.isnan(t)
    assert M.convergence_point(_trace([0, 0, 0], true=0, duration=4.0)) == (0.0, 0.0)


def test_accuracy_vs_fraction_uses_prior_before_first_update_and_ties():
    G = 4
    # first update at t = 5 of a 10 s trajectory, correct from then on
    P = np.array([[0.7, 0.1, 0.1, 0.1], [0.7, 0.1, 0.1, 0.1]])
    tr = M.Trace([5.0, 8.0], P, 0, 10.0)
    curve = M.accuracy_vs_fraction([tr], fractions=[0.1, 0.4, 0.5, 1.0])
    assert curve.tolist() == pytest.approx([1 / G, 1 / G, 1.0, 1.0])
    # a two-way tie that includes the truth earns 1/2
    tie = M.Trace([0.0], np.array([[0.4, 0.4, 0.1, 0.1]]), 1, 1.0)
    assert M.accuracy_vs_fraction([tie], [1.0]).tolist() == [0.5]


def test_log_loss_and_brier_known_values():
    P = np.array([[0.5, 0.25, 0.25], [0.1, 0.8, 0.1]])
    y = [0, 2]
    assert M.log_loss(P, y) == pytest.approx((-math.log(0.5) - math.log(0.1)) / 2)
    b0 = 0.25 + 0.0625 + 0.0625
    b1 = 0.01 + 0.64 + 0.81
    assert M.brier_score(P, y) == pytest.approx((b0 + b1) / 2)
    # perfect and worst cases
    assert M.brier_score(np.eye(3), [0, 1, 2]) == 0.0
    assert M.brier_score(np.eye(3), [1, 2, 0]) == 2.0
    assert M.log_loss(np.eye(3), [1, 2, 0]) == pytest.approx(-math.log(1e-12))


def test_summarise_puts_it_together():
    traces = [_trace([0, 0, 0, 0], true=0, duration=4.0), _trace([1, 1, 1, 1], true=2, duration=4.0),
              _trace([2, 1, 1, 1], true=1, duration=4.0)]
    s = M.summarise(traces)
    assert s["n"] == 3 and s["top1"] == pytest.approx(2 / 3)
    assert s["acc_ovr"] == pytest.approx(M.paper_acc_from_top1(2 / 3, 3))
    assert s["recognition_time_s"]["rate"] == pytest.approx(2 / 3)
    assert s["recognition_time_s"]["mean"] == pytest.approx((2.0 + 3.0) / 2)
    assert s["recognition_times"] == [2.0, None, 3.0]
    assert s["convergence_fraction"]["mean"] == pytest.approx((0.0 + 0.25) / 2)
    assert len(s["accuracy_vs_fraction"]) == len(M.FRACTIONS)
    assert s["log_loss"] == pytest.approx((-math.log(0.9) - math.log(0.05) - math.log(0.9)) / 3)
    with pytest.raises(ValueError):
        M.summarise([])


def test_trace_validation():
    with pytest.raises(ValueError, match="duration"):
        M.Trace([0.0], [[1.0, 0.0]], 0, 0.0)
    with pytest.raises(ValueError, match="true_goal"):
        M.Trace([0.0], [[1.0, 0.0]], 2, 1.0)
    with pytest.raises(ValueError, match="K = 2"):
        M.Trace([0.0, 1.0], [[1.0, 0.0]], 0, 1.0)


def test_evaluation_cores_import_without_rclpy():
    code = ("import sys; sys.modules['rclpy'] = None\n"
            "import gr_drl_ros.core.metrics, gr_drl_ros.core.baselines, gr_drl_ros.evaluation.trajectories, gr_drl_ros.evaluation.cli\n"
            "print('ok')")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and "ok" in r.stdout, r.stderr
