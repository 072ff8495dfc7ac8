"""Running scores and posteriors from per-step scores: the sums the online recogniser
(:class:`gr_drl_ros.core.recognizer.Recognizer`) keeps one observation at a time and the
offline path (``evaluate sweep``, ``evaluate bag``, ``measures_study``) takes over whole
trajectories, here once so that they cannot drift apart: the floor and mixture of one
observation's score, which observations count (delivered and not held), forgetting, and the
softmax posterior. The rules themselves are in the module docstring of
:mod:`gr_drl_ros.core.recognizer`. No rclpy, no torch.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import TYPE_CHECKING, Optional, Sequence

import numpy as np

from gr_drl_ros.core.measures import floor_scores, measure_parts

if TYPE_CHECKING:
    from gr_drl_ros.core.recognizer import RecognizerConfig


def combine(action_part: np.ndarray, progress: np.ndarray, cfg: RecognizerConfig) -> np.ndarray:
    """One observation's score from its action part and its value progress: the floored action
    part, plus the progress (weighted by ``progress_weight`` in a mixture)."""
    act_m, prog_m = measure_parts(cfg.measure)
    x = floor_scores(action_part, cfg.floor) if act_m is not None else 0.0
    if prog_m is None:
        return x
    return x + (cfg.progress_weight if act_m is not None else 1.0) * progress


def held(cmds: np.ndarray, hold_below: float) -> np.ndarray:
    """(T,) bool: which of the (T, 2) commands are held, both ``|v|`` and ``|omega|`` below
    ``hold_below`` (none when it is 0); see "Holding" in the module docstring."""
    c = np.asarray(cmds, dtype=np.float64)
    if c.ndim != 2 or c.shape[1] != 2:
        raise ValueError(f"commands have shape {c.shape}, expected (T, 2)")
    return np.all(np.abs(c) < hold_below, axis=1)


def counted_steps(T: int, cfg: RecognizerConfig, delivered: Optional[np.ndarray] = None,
                  cmds: Optional[np.ndarray] = None) -> np.ndarray:
    """(T,) bool: the steps that change the running scores, the delivered ones not held.

    Raises:
        ValueError: a mask or commands of the wrong shape, or ``hold_below`` > 0 without ``cmds``.
    """
    m = np.ones(T, bool) if delivered is None else np.asarray(delivered, bool)
    if m.shape != (T,):
        raise ValueError(f"delivery mask has shape {m.shape}, expected ({T},)")
    if cfg.hold_below == 0.0:
        return m
    if cmds is None:
        raise ValueError(f"hold_below={cfg.hold_below:g} needs the observed commands (cmds)")
    h = held(cmds, cfg.hold_below)
    if h.shape != (T,):
        raise ValueError(f"commands for {h.size} steps, expected {T}")
    return m & ~h


def delivered_step_scores(step_scores: np.ndarray, cfg: RecognizerConfig,
                          delivered: Optional[np.ndarray] = None, cmds: Optional[np.ndarray] = None) -> np.ndarray:
    """The score each delivered observation adds (after ``score_floor``; 0 at undelivered and
    held steps).

    Args:
        step_scores: (T, G) or, for a progress measure, (T, 2, G) from :func:`score_batch`.
        cfg: measure, score_floor, progress_weight and hold_below are used.
        delivered: (T,) bool mask, None = all.
        cmds: (T, 2) observed commands, needed when ``hold_below`` > 0.
    Returns:
        (T, G).
    """
    x = np.asarray(step_scores, dtype=np.float64)
    progress = measure_parts(cfg.measure)[1] is not None
    want = 3 if progress else 2
    if x.ndim != want or (progress and x.shape[1] != 2):
        shape = "(T, 2, G)" if progress else "(T, G)"
        raise ValueError(f"step scores have shape {x.shape}, expected {shape} for measure '{cfg.measure}'")
    T = x.shape[0]
    m = counted_steps(T, cfg, delivered, cmds)
    if not progress:
        return np.where(m[:, None], floor_scores(x, cfg.floor), 0.0)
    idx = np.flatnonzero(m)
    v = x[idx, 1]
    dv = np.zeros_like(v)
    dv[1:] = v[1:] - v[:-1]
    out = np.zeros((T, x.shape[2]))
    out[idx] = combine(x[idx, 0], dv, cfg)
    return out


def _replace_floor(cfg: RecognizerConfig) -> RecognizerConfig:
    """``cfg`` without its score floor."""
    if cfg.score_floor == 0.0:
        return cfg
    return replace(cfg, score_floor=0.0)


def _log_prior(prior: Optional[Sequence[float]], n_goals: int) -> np.ndarray:
    if prior is None:
        return np.full(n_goals, -math.log(n_goals))
    p = np.asarray(prior, dtype=np.float64)
    if p.shape != (n_goals,):
        raise ValueError(f"prior has {p.size} weights for {n_goals} goals")
    return np.log(p / p.sum())


def softmax_posterior(scores: np.ndarray, temperature: float, log_prior: np.ndarray) -> np.ndarray:
    """softmax(scores / temperature + log_prior) along the last axis; finite, sums to 1."""
    # shift by the max before dividing so that huge scores / tiny temperatures cannot overflow
    s = np.clip(np.asarray(scores, dtype=np.float64), -1e300, 1e300)
    with np.errstate(over="ignore"):
        z = (s - s.max(-1, keepdims=True)) / temperature + log_prior
    z = z - z.max(-1, keepdims=True)
    e = np.exp(z)
    return e / e.sum(-1, keepdims=True)


def goal_distances(poses: np.ndarray, goals: np.ndarray) -> np.ndarray:
    """(T, G) straight-line distances (m) from each of the (T, >= 2) poses' positions to the
    (G, 2) goals: the distance term's input (``distance_weight``)."""
    p = np.asarray(poses, dtype=np.float64)
    g = np.asarray(goals, dtype=np.float64).reshape(-1, 2)
    return np.hypot(p[:, None, 0] - g[None, :, 0], p[:, None, 1] - g[None, :, 1])


def distance_term(distances: Optional[np.ndarray], cfg: RecognizerConfig, T: int, G: int,
                  delivered: Optional[np.ndarray] = None) -> np.ndarray:
    """(T, G) what the distance term takes from the running scores at each step:
    ``distance_weight`` times the distances at the last delivered observation (held ones
    included; zeros before the first), so that an undelivered step changes nothing.

    Raises:
        ValueError: ``distance_weight`` > 0 without ``distances``, or distances of the wrong shape.
    """
    if cfg.distance_weight == 0.0:
        return np.zeros((T, G))
    if distances is None:
        raise ValueError(f"distance_weight={cfg.distance_weight:g} needs the observed poses' goal distances")
    d = np.asarray(distances, dtype=np.float64)
    if d.shape != (T, G):
        raise ValueError(f"goal distances have shape {d.shape}, expected ({T}, {G})")
    if delivered is None:
        return cfg.distance_weight * d
    m = np.asarray(delivered, bool)
    return cfg.distance_weight * carried(d[m], m)


def posteriors_from_scores(step_scores: np.ndarray, cfg: RecognizerConfig, delivered: Optional[np.ndarray] = None,
                           cmds: Optional[np.ndarray] = None,
                           distances: Optional[np.ndarray] = None) -> tuple[np.ndarray, np.ndarray]:
    """Running scores and posteriors over time from per-step scores (offline path).

    Row t is the recogniser's state after step t: undelivered and held steps leave the sums
    unchanged (the prior before the first delivered step). Equal to feeding the delivered
    observations one by one to :meth:`Recognizer.update`.

    Args:
        step_scores: (T, G) or (T, 2, G) from :func:`score_batch`.
        cfg: measure, temperature, prior, forgetting, score_floor, progress_weight,
            hold_below and distance_weight are used.
        delivered: (T,) bool mask (from :func:`gr_drl_ros.core.filters.delivery_mask`), None = all.
        cmds: (T, 2) observed commands, needed when ``hold_below`` > 0.
        distances: (T, G) :func:`goal_distances` of the observed poses, needed when
            ``distance_weight`` > 0.
    Returns:
        (running scores (T, G), posteriors (T, G): the softmax of the running scores less the
        distance term, :func:`distance_term`).
    """
    running, logits = running_and_logits(step_scores, cfg, delivered, cmds, distances)
    return running, softmax_posterior(logits, cfg.temperature, _log_prior(cfg.prior, running.shape[1]))


def running_and_logits(step_scores: np.ndarray, cfg: RecognizerConfig, delivered: Optional[np.ndarray] = None,
                       cmds: Optional[np.ndarray] = None,
                       distances: Optional[np.ndarray] = None) -> tuple[np.ndarray, np.ndarray]:
    """(running scores (T, G), the running scores less the distance term (T, G): what the
    posterior is the softmax of); the arguments of :func:`posteriors_from_scores`."""
    x = delivered_step_scores(step_scores, cfg, delivered, cmds)
    T, G = x.shape
    m = counted_steps(T, cfg, delivered, cmds)
    if cfg.forgetting == 0.0:
        running = np.cumsum(x, axis=0)
    else:
        running = _forgetting_sums(x, m, 1.0 - cfg.forgetting)
    if cfg.distance_weight == 0.0:
        return running, running
    return running, running - distance_term(distances, cfg, T, G, delivered)


def _forgetting_sums(x: np.ndarray, counted: np.ndarray, keep: float) -> np.ndarray:
    """Rows of ``S <- keep * S + x_t`` over the counted rows, each other row holding the last
    counted one's (zeros before the first): the first-order recursion run by
    :func:`scipy.signal.lfilter` (y_n = x_n + keep * y_(n-1), the same two operations as
    :meth:`gr_drl_ros.core.recognizer.Recognizer.update`, bit for bit) instead of a Python
    step per row (6x faster on 100,000 rows)."""
    from scipy.signal import lfilter

    rows = np.flatnonzero(counted)
    if not len(rows):
        return np.zeros_like(x)
    return carried(lfilter([1.0], [1.0, -keep], x[rows], axis=0), counted)


def carried(values: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """(T, ...) rows of ``values`` (one per True of the (T,) ``mask``), each row of the mask's
    False steps holding the last True one's (zeros before the first): what a recogniser holds
    over steps it does not take."""
    m = np.asarray(mask, bool)
    at = np.cumsum(m) - 1  # the last True row at or before each row
    out = np.zeros((len(m),) + np.shape(values)[1:])
    out[at >= 0] = values[at[at >= 0]]
    return out
