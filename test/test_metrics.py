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
    p = np.where(rng.random(200) < 0.1, M.NO_ANSWER, p)  # some ties too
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


def test_recognised_means_right_to_the_end():
    # right at three consecutive updates early on, then wrong to the end: not recognised
    tr = _trace([0, 0, 0, 1, 1, 1], true=0, duration=6.0)
    assert math.isnan(M.recognition_time(tr)[0])
    assert M.censored_recognition_time(tr) == (6.0, 1.0, False)
    # right early, wrong in the middle, right again for the last three: recognised when the
    # final run reaches three updates (t = 6), not at the first run (t = 2)
    tr = _trace([0, 0, 0, 1, 0, 0, 0], true=0, duration=10.0)
    assert M.recognition_time(tr) == (6.0, 0.6)
    assert M.censored_recognition_time(tr) == (6.0, 0.6, True)
    # right at the last two updates only: not recognised; right from the start: at the third
    assert math.isnan(M.recognition_time(_trace([1, 1, 0, 0], true=0))[0])
    assert M.recognition_time(_trace([0, 0, 0, 0, 0], true=0, duration=5.0)) == (2.0, 0.4)
    # a tie in the final run breaks it
    P = np.array([[0.8, 0.1, 0.1]] * 3 + [[0.45, 0.45, 0.1]] + [[0.8, 0.1, 0.1]] * 2)
    assert math.isnan(M.recognition_time(M.Trace(np.arange(6.0), P, 0, 6.0))[0])


def test_censored_recognition_time_counts_unrecognised_trials_at_their_end():
    traces = [_trace([0, 0, 0, 0], true=0, duration=4.0),       # recognised at t = 2
              _trace([1, 1, 1, 1], true=0, duration=8.0),       # never: counted at 8 s
              _trace([1, 0, 0, 0, 0], true=0, duration=10.0)]   # recognised at t = 3
    s = M.summarise(traces)
    rt = s["recognition_time_s"]
    assert rt["mean"] == pytest.approx((2.0 + 8.0 + 3.0) / 3)
    assert rt["mean_recognised"] == pytest.approx(2.5)
    assert rt["rate"] == s["recognised_rate"] == pytest.approx(2 / 3)
    assert s["recognition_fraction"]["mean"] == pytest.approx((0.5 + 1.0 + 0.3) / 3)
    assert s["recognised"] == [True, False, True]
    assert s["recognition_times"] == [2.0, None, 3.0]
    # a final tie lands in the confusion matrix's last column (no answer), and is wrong
    tie = M.Trace([0.0, 1.0], np.array([[0.8, 0.1, 0.1], [0.45, 0.45, 0.1]]), 0, 2.0)
    s = M.summarise(traces + [tie])
    assert s["confusion"] == [[2, 1, 0, 1], [0, 0, 0, 0], [0, 0, 0, 0]]
    assert s["top1"] == pytest.approx(2 / 4)


def test_headline_accuracy_at_25_50_75_and_online_accuracy():
    # wrong until t = 5 of 10 s, right from then on
    P = np.array([[0.1, 0.8, 0.1]] * 5 + [[0.8, 0.1, 0.1]] * 5)
    tr = M.Trace(np.arange(10.0), P, 0, 10.0)
    s = M.summarise([tr])
    assert s["accuracy_at"] == {"0.25": 0.0, "0.5": 1.0, "0.75": 1.0}
    # fractions 0.1..1.0 -> times 1..10: posteriors at t = 1..4 wrong, 5..10 right
    assert s["online_accuracy"] == pytest.approx(0.6) == M.online_accuracy([tr])
    assert s["accuracy_vs_fraction"] == pytest.approx([0, 0, 0, 0, 1, 1, 1, 1, 1, 1])


def test_convergence_point():
    tr = _trace([1, 0, 1, 0, 0, 0], true=0, duration=6.0)
    assert M.convergence_point(tr) == (3.0, 0.5)
    assert M.convergence_point(_trace([0, 0, 1], true=0)) != M.convergence_point(_trace([0, 0, 0], true=0))
    t, _ = M.convergence_point(_trace([0, 0, 1], true=0))
    assert math.isnan(t)
    assert M.convergence_point(_trace([0, 0, 0], true=0, duration=4.0)) == (0.0, 0.0)


def test_accuracy_vs_fraction_uses_prior_before_first_update_and_ties_score_zero():
    # first update at t = 5 of a 10 s trajectory, correct from then on; before it the
    # uniform prior is a tie of every goal: no answer, so 0 (not the chance rate)
    P = np.array([[0.7, 0.1, 0.1, 0.1], [0.7, 0.1, 0.1, 0.1]])
    tr = M.Trace([5.0, 8.0], P, 0, 10.0)
    curve = M.accuracy_vs_fraction([tr], fractions=[0.1, 0.4, 0.5, 1.0])
    assert curve.tolist() == [0.0, 0.0, 1.0, 1.0]
    # a two-way tie that includes the truth, at the lowest index or not, is not right
    for true in (0, 1):
        tie = M.Trace([0.0], np.array([[0.4, 0.4, 0.1, 0.1]]), true, 1.0)
        assert M.accuracy_vs_fraction([tie], [1.0]).tolist() == [0.0]


def test_answers_treat_ties_as_no_answer():
    P = np.array([[0.25, 0.25, 0.25, 0.25], [0.4, 0.4, 0.1, 0.1], [0.1, 0.7, 0.1, 0.1],
                  [0.5, 0.5 - 1e-15, 0.0, 0.0], [0.5, 0.49, 0.01, 0.0]])
    assert M.answers(P).tolist() == [M.NO_ANSWER, M.NO_ANSWER, 1, M.NO_ANSWER, 0]
    assert M.answer([0.2, 0.2, 0.6]) == 2
    # np.argmax would have said 0 for the uniform posterior: right for a trial to G1
    uniform = M.Trace([0.0, 1.0], np.full((2, 3), 1 / 3), 0, 2.0)
    assert int(np.argmax(uniform.final_posterior())) == 0
    assert uniform.final_prediction() == M.NO_ANSWER
    assert uniform.predictions.tolist() == [M.NO_ANSWER] * 2
    assert math.isnan(M.recognition_time(uniform)[0])


def test_a_final_tie_is_wrong_in_every_label_metric():
    y = [0, 0, 1, 1]
    p = [0, M.NO_ANSWER, 1, 1]
    assert M.top1_accuracy(y, p) == 0.75
    assert M.confusion_matrix(y, p, 2).tolist() == [[1, 0], [0, 2]]
    assert M.no_answer_counts(y, p, 2).tolist() == [1, 0]
    prec, rec, f1 = M.macro_prf(y, p, 2)
    assert prec == 1.0 and rec == pytest.approx((0.5 + 1.0) / 2)
    # the paper's acc counts the tie as a wrong answer (one FN, one FP): the relation holds
    assert M.one_vs_rest_accuracy(y, p, 2) == pytest.approx(M.paper_acc_from_top1(0.75, 2)) == 0.75
    with pytest.raises(ValueError, match="y_true holds a label outside 0..1"):
        M.confusion_matrix([M.NO_ANSWER], [0], 2)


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
    # the unrecognised trial counts at its end (4 s)
    assert s["recognition_time_s"]["mean"] == pytest.approx((2.0 + 4.0 + 3.0) / 3)
    assert s["recognition_time_s"]["mean_recognised"] == pytest.approx((2.0 + 3.0) / 2)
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
