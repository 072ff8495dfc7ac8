"""Goal-recognition metrics, defined once (design section 5; paper section 5).

Everything here is pure numpy over plain arrays, so the offline sweep, the bag evaluator and
the tests use the same definitions. Two kinds of input:

- **labels**: ``y_true`` and ``y_pred``, integer goal indices in ``0..G-1`` (one per trial;
  ``y_pred`` may also be :data:`NO_ANSWER`);
- **a trace** of one trial: the times of the observer's updates (seconds of sim time since
  the trajectory began), the posterior after each update ``(K, G)``, the true goal index and
  the trajectory's duration.

Definitions (the choices are stated so the numbers can be reproduced):

- *the answer* of a posterior: the goal with the highest probability when exactly one goal
  holds it; a tie at the maximum (the uniform prior, a recogniser that cannot tell goals
  apart) is *no answer* (:data:`NO_ANSWER`), which is never right. ``np.argmax`` would hand a
  tie to the lowest goal index, which flatters whoever drives to G1.
- *top-1 accuracy*: fraction of trials whose final answer is the true goal. For single-label
  predictions this equals micro precision, recall and F1.
- *macro precision / recall / F1*: per goal (one-vs-rest) precision, recall and F1, averaged
  over goals with equal weight; a goal never predicted has precision 0, a goal never true
  has recall 0 (scikit-learn's ``zero_division=0``). Macro F1 is the mean of per-goal F1.
  A trial with no answer is a false negative of its true goal and a false positive of none.
- *one-vs-rest accuracy* (the paper's "acc"): the binary accuracy (TP + TN) / N of each
  goal's one-vs-rest problem, averaged over goals. Every wrong single-label prediction is
  one false negative (its true goal) and one false positive (the predicted goal), so
  ``acc = 1 - 2 (1 - top1) / G`` exactly (:func:`paper_acc_from_top1`); a trial with no
  answer is counted as one false negative and one false positive, like a wrong answer.
- *recognised*: the answer is the true goal at the last update and has been at least at
  the last three consecutive observer updates (a trial whose answer later turns wrong, or
  ends wrong, is not recognised).
- *recognition time*: for a recognised trial, the time of the update at which the final
  run of right answers reached three updates (the moment an observer could announce it and
  not take it back), in seconds and as a fraction of the trajectory's duration; NaN when the
  trial is not recognised (:func:`recognition_time`). The *censored* recognition time counts
  an unrecognised trial at its end (its duration, fraction 1): :func:`censored_recognition_time`;
  the summaries report its mean with the recognised rate beside it.
- *convergence point*: the time (and fraction) of the first update after which the answer
  stays the true goal to the end; NaN when the final answer is wrong (or a tie).
- *accuracy against the fraction seen*: at each fraction f, the posterior after the last
  update with time <= f * duration; before any update it is the prior (uniform). A tie at the
  maximum is no answer and scores 0, so an uninformed uniform posterior scores 0, not the
  chance rate. *Online accuracy* is the mean over the fractions 0.1, 0.2, ..., 1.0 of each
  drive; the headline also quotes the accuracy at 25, 50 and 75 % (:data:`HEADLINE_FRACTIONS`).
- *calibration*: log loss ``-log p(true)`` (p clipped at 1e-12) and the multi-class Brier
  score ``sum_g (p_g - [g = true])^2`` (0 best, 2 worst), of the final posterior and averaged
  over the fraction grid ("online").
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterable, Sequence

import numpy as np

#: fractions of the trajectory at which the online metrics are taken
FRACTIONS: tuple[float, ...] = tuple(np.round(np.linspace(0.1, 1.0, 10), 2))
#: fractions at which the headline tables quote the accuracy (25, 50 and 75 % of the drive)
HEADLINE_FRACTIONS: tuple[float, ...] = (0.25, 0.5, 0.75)
#: consecutive correct updates that count as recognised (paper section 5.2.3)
CONSECUTIVE = 3
#: the answer of a posterior whose maximum is shared by several goals
NO_ANSWER = -1
#: two probabilities closer than this count as tied
TIE_TOL = 1e-12
_EPS = 1e-12


def answers(posteriors: np.ndarray) -> np.ndarray:
    """The answer of each row of ``posteriors`` (..., G): the index of the single most
    probable goal, or :data:`NO_ANSWER` where the maximum is tied (within :data:`TIE_TOL`)."""
    p = np.asarray(posteriors, dtype=float)
    if p.shape[-1] == 0:
        raise ValueError("posteriors have no goals")
    best = np.argmax(p, axis=-1)
    n_top = np.sum(p >= np.max(p, axis=-1, keepdims=True) - TIE_TOL, axis=-1)
    return np.where(n_top == 1, best, NO_ANSWER)


def answer(posterior: Sequence[float]) -> int:
    """The answer of one posterior (G,): see :func:`answers`."""
    return int(answers(np.asarray(posterior, dtype=float).reshape(1, -1))[0])


# ---- label metrics ---------------------------------------------------------------------------


def _labels(y_true: Sequence[int], y_pred: Sequence[int], n_goals: int) -> tuple[np.ndarray, np.ndarray]:
    t = np.asarray(y_true, dtype=int).ravel()
    p = np.asarray(y_pred, dtype=int).ravel()
    if t.shape != p.shape:
        raise ValueError(f"y_true has {t.size} labels but y_pred has {p.size}")
    if n_goals < 1:
        raise ValueError(f"n_goals must be >= 1, got {n_goals}")
    for name, a, lo in (("y_true", t, 0), ("y_pred", p, NO_ANSWER)):
        if a.size and (a.min() < lo or a.max() >= n_goals):
            raise ValueError(f"{name} holds a label outside {lo}..{n_goals - 1}: {sorted(set(a.tolist()))}")
    return t, p


def confusion_matrix(y_true: Sequence[int], y_pred: Sequence[int], n_goals: int) -> np.ndarray:
    """``C[i, j]`` = number of trials with true goal i predicted as j; trials with no answer
    (:data:`NO_ANSWER`) are in no column (see :func:`no_answer_counts`)."""
    t, p = _labels(y_true, y_pred, n_goals)
    c = np.zeros((n_goals, n_goals), dtype=int)
    ok = p != NO_ANSWER
    np.add.at(c, (t[ok], p[ok]), 1)
    return c


def no_answer_counts(y_true: Sequence[int], y_pred: Sequence[int], n_goals: int) -> np.ndarray:
    """(G,) number of trials of each true goal that ended with no answer (a tie)."""
    t, p = _labels(y_true, y_pred, n_goals)
    return np.bincount(t[p == NO_ANSWER], minlength=n_goals)


def top1_accuracy(y_true: Sequence[int], y_pred: Sequence[int]) -> float:
    """Fraction of trials predicted right (NaN for no trials); :data:`NO_ANSWER` is wrong."""
    t = np.asarray(y_true, dtype=int).ravel()
    p = np.asarray(y_pred, dtype=int).ravel()
    if t.shape != p.shape:
        raise ValueError(f"y_true has {t.size} labels but y_pred has {p.size}")
    return float(np.mean(t == p)) if t.size else float("nan")


def macro_prf(y_true: Sequence[int], y_pred: Sequence[int], n_goals: int) -> tuple[float, float, float]:
    """Macro precision, recall and F1 over the ``n_goals`` one-vs-rest problems.

    Returns:
        (precision, recall, f1), each the unweighted mean over goals; an undefined ratio
        (no predictions, or no true trials, of a goal) counts 0.
    """
    c = confusion_matrix(y_true, y_pred, n_goals)
    tp = np.diag(c).astype(float)
    pred = c.sum(0).astype(float)
    true = (c.sum(1) + no_answer_counts(y_true, y_pred, n_goals)).astype(float)
    prec = np.divide(tp, pred, out=np.zeros_like(tp), where=pred > 0)
    rec = np.divide(tp, true, out=np.zeros_like(tp), where=true > 0)
    f1 = np.divide(2 * prec * rec, prec + rec, out=np.zeros_like(tp), where=(prec + rec) > 0)
    return float(prec.mean()), float(rec.mean()), float(f1.mean())


def one_vs_rest_accuracy(y_true: Sequence[int], y_pred: Sequence[int], n_goals: int) -> float:
    """The paper's "acc": binary accuracy (TP+TN)/N of each goal's one-vs-rest problem, averaged.

    A trial with no answer costs what a wrong answer costs: the false negative of its true
    goal and one false positive (of no particular goal: only the total enters the mean), so
    ``acc = 1 - 2 (1 - top1) / G`` holds for every set of predictions.
    """
    c = confusion_matrix(y_true, y_pred, n_goals)
    none = no_answer_counts(y_true, y_pred, n_goals)
    n = c.sum() + none.sum()
    if n == 0:
        return float("nan")
    tp = np.diag(c)
    fp = c.sum(0) - tp
    fn = c.sum(1) + none - tp
    # mean over goals of (TP + TN) / N = 1 - (all FP + all FN) / (G N)
    return float(1.0 - (fp.sum() + fn.sum() + none.sum()) / (n_goals * n))


def paper_acc_from_top1(top1: float, n_goals: int) -> float:
    """One-vs-rest accuracy implied by a top-1 accuracy: ``1 - 2 (1 - top1) / G``."""
    return 1.0 - 2.0 * (1.0 - top1) / n_goals


def top1_from_paper_acc(acc: float, n_goals: int) -> float:
    """Inverse of :func:`paper_acc_from_top1` (the paper's "acc" 0.956 -> top-1 0.89 for G = 5)."""
    return 1.0 - (1.0 - acc) * n_goals / 2.0


# ---- traces ----------------------------------------------------------------------------------


@dataclass
class Trace:
    """What an online recogniser said during one trial.

    Attributes:
        times: (K,) seconds since the trajectory began, of each observer update, increasing.
        posteriors: (K, G) posterior after each update (rows sum to 1).
        true_goal: index of the true goal.
        duration: the trajectory's duration in seconds (> 0).
    """

    times: np.ndarray
    posteriors: np.ndarray
    true_goal: int
    duration: float

    def __post_init__(self) -> None:
        self.times = np.asarray(self.times, dtype=float).ravel()
        self.posteriors = np.asarray(self.posteriors, dtype=float)
        if self.posteriors.ndim != 2 or self.posteriors.shape[0] != self.times.size:
            raise ValueError(f"posteriors must be (K, G) with K = {self.times.size} updates, "
                             f"got shape {self.posteriors.shape}")
        if not self.duration > 0:
            raise ValueError(f"duration must be > 0, got {self.duration}")
        if not 0 <= self.true_goal < self.n_goals:
            raise ValueError(f"true_goal {self.true_goal} outside 0..{self.n_goals - 1}")

    @property
    def n_goals(self) -> int:
        return int(self.posteriors.shape[1])

    @property
    def predictions(self) -> np.ndarray:
        """(K,) answer after each update (:data:`NO_ANSWER` where the maximum is tied)."""
        return answers(self.posteriors) if self.times.size else np.zeros(0, int)

    def final_posterior(self) -> np.ndarray:
        """The posterior after the last update (uniform when there was none)."""
        if self.times.size == 0:
            return np.full(self.n_goals, 1.0 / self.n_goals)
        return self.posteriors[-1]

    def final_prediction(self) -> int:
        """The final answer (:data:`NO_ANSWER` for a tie, and for a trial with no update)."""
        return answer(self.final_posterior())

    def posterior_at(self, t: float) -> np.ndarray:
        """The posterior after the last update at or before time ``t`` (the prior before any)."""
        k = int(np.searchsorted(self.times, t + 1e-9, side="right")) - 1
        if k < 0:
            return np.full(self.n_goals, 1.0 / self.n_goals)
        return self.posteriors[k]


def _final_run(trace: Trace) -> int:
    """How many of the last updates in a row gave the true goal as the answer."""
    ok = trace.predictions == trace.true_goal
    wrong = np.flatnonzero(~ok)
    return int(ok.size if wrong.size == 0 else ok.size - 1 - wrong[-1])


def recognition_time(trace: Trace, consecutive: int = CONSECUTIVE) -> tuple[float, float]:
    """When the trial was recognised: the answer was right at ``consecutive`` consecutive
    updates and stayed right to the end (see the module docstring).

    Returns:
        (seconds, fraction of the trajectory) of the update at which the final run of right
        answers reached ``consecutive`` updates; (nan, nan) when the trial is not recognised
        (the final run is shorter, or the final answer is wrong).
    """
    if consecutive < 1:
        raise ValueError(f"consecutive must be >= 1, got {consecutive}")
    run = _final_run(trace)
    if run < consecutive:
        return float("nan"), float("nan")
    k = trace.times.size - run + consecutive - 1
    t = float(trace.times[k])
    return t, t / trace.duration


def censored_recognition_time(trace: Trace, consecutive: int = CONSECUTIVE) -> tuple[float, float, bool]:
    """:func:`recognition_time` with an unrecognised trial counted at its end.

    Returns:
        (seconds, fraction, recognised): the recognition time and fraction when recognised,
        else the trajectory's duration and 1.0.
    """
    t, f = recognition_time(trace, consecutive)
    if math.isnan(t):
        return float(trace.duration), 1.0, False
    return t, f, True


def convergence_point(trace: Trace) -> tuple[float, float]:
    """Time (and fraction) of the first update after which the argmax stays right.

    Returns:
        (seconds, fraction); (nan, nan) when the final answer is wrong or there were no updates.
    """
    ok = trace.predictions == trace.true_goal
    if ok.size == 0 or not ok[-1]:
        return float("nan"), float("nan")
    wrong = np.flatnonzero(~ok)
    k = 0 if wrong.size == 0 else int(wrong[-1]) + 1
    t = float(trace.times[k])
    return t, t / trace.duration


def accuracy_vs_fraction(traces: Iterable[Trace], fractions: Sequence[float] = FRACTIONS) -> np.ndarray:
    """Mean accuracy of the answer at each fraction of the trajectory seen (a tie scores 0)."""
    rows = [[float(answer(tr.posterior_at(f * tr.duration)) == tr.true_goal) for f in fractions]
            for tr in traces]
    if not rows:
        return np.full(len(fractions), np.nan)
    return np.asarray(rows, dtype=float).mean(0)


def online_accuracy(traces: Iterable[Trace], fractions: Sequence[float] = FRACTIONS) -> float:
    """The headline online accuracy: :func:`accuracy_vs_fraction` averaged over the fractions
    (by default 10 %, 20 %, ..., 100 % of each drive)."""
    return float(np.mean(accuracy_vs_fraction(traces, fractions)))


def log_loss(posteriors: np.ndarray, y_true: Sequence[int]) -> float:
    """Mean ``-log p(true goal)`` over rows of ``posteriors`` (N, G)."""
    p = np.asarray(posteriors, dtype=float)
    t = np.asarray(y_true, dtype=int).ravel()
    if p.ndim != 2 or p.shape[0] != t.size:
        raise ValueError(f"posteriors must be (N, G) with N = {t.size}, got {p.shape}")
    return float(np.mean(-np.log(np.clip(p[np.arange(t.size), t], _EPS, 1.0)))) if t.size else float("nan")


def brier_score(posteriors: np.ndarray, y_true: Sequence[int]) -> float:
    """Mean multi-class Brier score ``sum_g (p_g - onehot_g)^2`` (0 best, 2 worst)."""
    p = np.asarray(posteriors, dtype=float)
    t = np.asarray(y_true, dtype=int).ravel()
    if p.ndim != 2 or p.shape[0] != t.size:
        raise ValueError(f"posteriors must be (N, G) with N = {t.size}, got {p.shape}")
    if not t.size:
        return float("nan")
    onehot = np.zeros_like(p)
    onehot[np.arange(t.size), t] = 1.0
    return float(np.mean(np.sum((p - onehot) ** 2, axis=1)))


def _nanstats(x: np.ndarray) -> dict:
    x = np.asarray(x, dtype=float)
    good = x[np.isfinite(x)]
    if good.size == 0:
        return {"mean": None, "median": None, "std": None, "rate": 0.0}
    return {"mean": float(good.mean()), "median": float(np.median(good)), "std": float(good.std()),
            "rate": float(good.size / x.size)}


def _censored_stats(censored: np.ndarray, recognised: np.ndarray) -> dict:
    """Stats of a censored time: mean / median / std over every trial (unrecognised ones at
    their end), ``rate`` the recognised fraction, ``mean_recognised`` the mean over the
    recognised trials only (None when there is none)."""
    c = np.asarray(censored, dtype=float)
    ok = np.asarray(recognised, dtype=bool)
    return {"mean": float(c.mean()), "median": float(np.median(c)), "std": float(c.std()),
            "rate": float(ok.mean()), "mean_recognised": float(c[ok].mean()) if ok.any() else None}


def summarise(traces: Sequence[Trace], fractions: Sequence[float] = FRACTIONS,
              consecutive: int = CONSECUTIVE,
              headline_fractions: Sequence[float] = HEADLINE_FRACTIONS) -> dict:
    """Every metric of this module over a set of trials (one condition, one recogniser).

    Returns:
        A JSON-ready dict: ``n``, ``top1``, ``acc_ovr`` (the paper's acc), ``precision``,
        ``recall``, ``f1`` (macro), ``confusion`` (G rows of true goals by G + 1 columns: the
        predicted goals, then the trials that ended in a tie, with no answer),
        ``recognition_time_s`` / ``recognition_fraction`` (censored: ``mean``, ``median``,
        ``std`` over every trial with the unrecognised ones at their end, ``rate`` the
        recognised fraction, ``mean_recognised`` over the recognised trials only),
        ``recognised_rate``, ``convergence_fraction`` (``mean``, ``median``, ``std`` over the
        trials where defined, ``rate`` the fraction where defined), ``accuracy_vs_fraction``
        (with ``fractions``), ``online_accuracy`` (its mean), ``accuracy_at`` (the accuracy at
        each of ``headline_fractions``, keyed by the fraction as a string such as ``"0.25"``),
        ``log_loss`` / ``brier`` (final) and ``log_loss_online`` / ``brier_online``, and the
        raw per-trial ``recognition_times`` (unrecognised as None) and ``recognised``.
    """
    if not traces:
        raise ValueError("no traces to summarise")
    G = traces[0].n_goals
    if any(tr.n_goals != G for tr in traces):
        raise ValueError("traces disagree on the number of goals")
    y = np.array([tr.true_goal for tr in traces])
    pred = np.array([tr.final_prediction() for tr in traces])
    final = np.stack([tr.final_posterior() for tr in traces])
    prec, rec, f1 = macro_prf(y, pred, G)
    rt = np.array([recognition_time(tr, consecutive) for tr in traces])
    cens = np.array([censored_recognition_time(tr, consecutive) for tr in traces])
    recognised = cens[:, 2].astype(bool)
    conv = np.array([convergence_point(tr) for tr in traces])
    at_head = accuracy_vs_fraction(traces, headline_fractions)
    at_f = np.stack([np.stack([tr.posterior_at(f * tr.duration) for f in fractions]) for tr in traces])
    y_f = np.repeat(y, len(fractions))
    curve = accuracy_vs_fraction(traces, fractions)
    return {
        "n": int(len(traces)), "n_goals": G,
        "top1": top1_accuracy(y, pred),
        "acc_ovr": one_vs_rest_accuracy(y, pred, G),
        "precision": prec, "recall": rec, "f1": f1,
        "confusion": np.column_stack([confusion_matrix(y, pred, G), no_answer_counts(y, pred, G)]).tolist(),
        "recognition_time_s": _censored_stats(cens[:, 0], recognised),
        "recognition_fraction": _censored_stats(cens[:, 1], recognised),
        "recognised_rate": float(recognised.mean()),
        "convergence_fraction": _nanstats(conv[:, 1]),
        "fractions": [float(f) for f in fractions],
        "accuracy_vs_fraction": [float(a) for a in curve],
        "online_accuracy": float(np.mean(curve)),
        "accuracy_at": {f"{float(f):g}": float(a) for f, a in zip(headline_fractions, at_head)},
        "log_loss": log_loss(final, y), "brier": brier_score(final, y),
        "log_loss_online": log_loss(at_f.reshape(-1, G), y_f),
        "brier_online": brier_score(at_f.reshape(-1, G), y_f),
        "recognition_times": [None if not np.isfinite(v) else float(v) for v in rt[:, 0]],
        "recognised": [bool(v) for v in recognised],
    }
