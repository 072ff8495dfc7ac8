"""Goal-recognition metrics, defined once (design section 5; paper section 5).

Everything here is pure numpy over plain arrays, so the offline sweep, the bag evaluator and
the tests use the same definitions. Two kinds of input:

- **labels**: ``y_true`` and ``y_pred``, integer goal indices in ``0..G-1`` (one per trial);
- **a trace** of one trial: the times of the observer's updates (seconds of sim time since
  the trajectory began), the posterior after each update ``(K, G)``, the true goal index and
  the trajectory's duration.

Definitions (the choices are stated so the numbers can be reproduced):

- *top-1 accuracy*: fraction of trials whose final argmax is the true goal. For single-label
  predictions this equals micro precision, recall and F1.
- *macro precision / recall / F1*: per goal (one-vs-rest) precision, recall and F1, averaged
  over goals with equal weight; a goal never predicted has precision 0, a goal never true
  has recall 0 (scikit-learn's ``zero_division=0``). Macro F1 is the mean of per-goal F1.
- *one-vs-rest accuracy* (the paper's "acc"): the binary accuracy (TP + TN) / N of each
  goal's one-vs-rest problem, averaged over goals. Every wrong single-label prediction is
  one false negative (its true goal) and one false positive (the predicted goal), so
  ``acc = 1 - 2 (1 - top1) / G`` exactly: :func:`paper_acc_from_top1`.
- *recognition time*: the time of the first update at which the argmax has been the true
  goal at three consecutive observer updates (the third of them, the moment an observer
  could announce it), in seconds and as a fraction of the trajectory's duration; NaN when
  that never happens.
- *convergence point*: the time (and fraction) of the first update after which the argmax
  stays on the true goal to the end; NaN when the final answer is wrong.
- *accuracy against the fraction seen*: at each fraction f, the posterior after the last
  update with time <= f * duration; before any update it is the prior (uniform). Ties at the
  maximum are credited 1 / (number tied) when the true goal is among them, so an
  uninformed uniform posterior scores the chance rate 1/G.
- *calibration*: log loss ``-log p(true)`` (p clipped at 1e-12) and the multi-class Brier
  score ``sum_g (p_g - [g = true])^2`` (0 best, 2 worst), of the final posterior and averaged
  over the fraction grid ("online").
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable, Sequence

import numpy as np

#: fractions of the trajectory at which the online metrics are taken
FRACTIONS: tuple[float, ...] = tuple(np.round(np.linspace(0.1, 1.0, 10), 2))
#: consecutive correct updates that count as recognised (paper section 5.2.3)
CONSECUTIVE = 3
_EPS = 1e-12


# ---- label metrics ---------------------------------------------------------------------------


def _labels(y_true: Sequence[int], y_pred: Sequence[int], n_goals: int) -> tuple[np.ndarray, np.ndarray]:
    t = np.asarray(y_true, dtype=int).ravel()
    p = np.asarray(y_pred, dtype=int).ravel()
    if t.shape != p.shape:
        raise ValueError(f"y_true has {t.size} labels but y_pred has {p.size}")
    if n_goals < 1:
        raise ValueError(f"n_goals must be >= 1, got {n_goals}")
    for name, a in (("y_true", t), ("y_pred", p)):
        if a.size and (a.min() < 0 or a.max() >= n_goals):
            raise ValueError(f"{name} holds a label outside 0..{n_goals - 1}: {sorted(set(a.tolist()))}")
    return t, p


def confusion_matrix(y_true: Sequence[int], y_pred: Sequence[int], n_goals: int) -> np.ndarray:
    """``C[i, j]`` = number of trials with true goal i predicted as j."""
    t, p = _labels(y_true, y_pred, n_goals)
    c = np.zeros((n_goals, n_goals), dtype=int)
    np.add.at(c, (t, p), 1)
    return c


def top1_accuracy(y_true: Sequence[int], y_pred: Sequence[int]) -> float:
    """Fraction of trials predicted right (NaN for no trials)."""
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
    true = c.sum(1).astype(float)
    prec = np.divide(tp, pred, out=np.zeros_like(tp), where=pred > 0)
    rec = np.divide(tp, true, out=np.zeros_like(tp), where=true > 0)
    f1 = np.divide(2 * prec * rec, prec + rec, out=np.zeros_like(tp), where=(prec + rec) > 0)
    return float(prec.mean()), float(rec.mean()), float(f1.mean())


def one_vs_rest_accuracy(y_true: Sequence[int], y_pred: Sequence[int], n_goals: int) -> float:
    """The paper's "acc": binary accuracy (TP+TN)/N of each goal's one-vs-rest problem, averaged."""
    c = confusion_matrix(y_true, y_pred, n_goals)
    n = c.sum()
    if n == 0:
        return float("nan")
    tp = np.diag(c)
    fp = c.sum(0) - tp
    fn = c.sum(1) - tp
    tn = n - tp - fp - fn
    return float(np.mean((tp + tn) / n))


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
        """(K,) argmax after each update."""
        return np.argmax(self.posteriors, axis=1) if self.times.size else np.zeros(0, int)

    def final_posterior(self) -> np.ndarray:
        """The posterior after the last update (uniform when there was none)."""
        if self.times.size == 0:
            return np.full(self.n_goals, 1.0 / self.n_goals)
        return self.posteriors[-1]

    def final_prediction(self) -> int:
        return int(np.argmax(self.final_posterior()))

    def posterior_at(self, t: float) -> np.ndarray:
        """The posterior after the last update at or before time ``t`` (the prior before any)."""
        k = int(np.searchsorted(self.times, t + 1e-9, side="right")) - 1
        if k < 0:
            return np.full(self.n_goals, 1.0 / self.n_goals)
        return self.posteriors[k]


def recognition_time(trace: Trace, consecutive: int = CONSECUTIVE) -> tuple[float, float]:
    """First time the argmax was right at ``consecutive`` consecutive updates.

    Returns:
        (seconds, fraction of the trajectory) of the last of those updates; (nan, nan) when
        it never happens.
    """
    if consecutive < 1:
        raise ValueError(f"consecutive must be >= 1, got {consecutive}")
    ok = trace.predictions == trace.true_goal
    run = 0
    for k, good in enumerate(ok):
        run = run + 1 if good else 0
        if run >= consecutive:
            t = float(trace.times[k])
            return t, t / trace.duration
    return float("nan"), float("nan")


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


def _credit(p: np.ndarray, true: int) -> float:
    top = np.flatnonzero(p >= p.max() - 1e-12)
    return 1.0 / top.size if true in top else 0.0


def accuracy_vs_fraction(traces: Iterable[Trace], fractions: Sequence[float] = FRACTIONS) -> np.ndarray:
    """Mean accuracy (tie-credited) of the posterior at each fraction of the trajectory seen."""
    rows = [[_credit(tr.posterior_at(f * tr.duration), tr.true_goal) for f in fractions] for tr in traces]
    if not rows:
        return np.full(len(fractions), np.nan)
    return np.asarray(rows, dtype=float).mean(0)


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


def summarise(traces: Sequence[Trace], fractions: Sequence[float] = FRACTIONS,
              consecutive: int = CONSECUTIVE) -> dict:
    """Every metric of this module over a set of trials (one condition, one recogniser).

    Returns:
        A JSON-ready dict: ``n``, ``top1``, ``acc_ovr`` (the paper's acc), ``precision``,
        ``recall``, ``f1`` (macro), ``confusion``, ``recognition_time_s`` /
        ``recognition_fraction`` / ``convergence_fraction`` (``mean``, ``median``, ``std`` over
        the trials where defined, and ``rate``: the fraction of trials where defined),
        ``accuracy_vs_fraction`` (with ``fractions``), ``online_accuracy`` (its mean),
        ``log_loss`` / ``brier`` (final) and ``log_loss_online`` / ``brier_online``, and
        the raw per-trial ``recognition_times`` (NaN as None) for distributions.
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
    conv = np.array([convergence_point(tr) for tr in traces])
    at_f = np.stack([np.stack([tr.posterior_at(f * tr.duration) for f in fractions]) for tr in traces])
    y_f = np.repeat(y, len(fractions))
    curve = accuracy_vs_fraction(traces, fractions)
    return {
        "n": int(len(traces)), "n_goals": G,
        "top1": top1_accuracy(y, pred),
        "acc_ovr": one_vs_rest_accuracy(y, pred, G),
        "precision": prec, "recall": rec, "f1": f1,
        "confusion": confusion_matrix(y, pred, G).tolist(),
        "recognition_time_s": _nanstats(rt[:, 0]),
        "recognition_fraction": _nanstats(rt[:, 1]),
        "convergence_fraction": _nanstats(conv[:, 1]),
        "fractions": [float(f) for f in fractions],
        "accuracy_vs_fraction": [float(a) for a in curve],
        "online_accuracy": float(np.mean(curve)),
        "log_loss": log_loss(final, y), "brier": brier_score(final, y),
        "log_loss_online": log_loss(at_f.reshape(-1, G), y_f),
        "brier_online": brier_score(at_f.reshape(-1, G), y_f),
        "recognition_times": [None if not np.isfinite(v) else float(v) for v in rt[:, 0]],
    }
