"""The scoring of :mod:`gr_drl_ros.evaluation.measures_study`: what each candidate says over a
set of trajectories, as seen under an observation condition (:class:`Observed`), as running score
parts at every step, so that its fitted settings (temperature, mixture weight) are a cheap
re-softmax; the tuning objective and its fit; the metrics of a fitted candidate. No rclpy.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Optional, Sequence

import numpy as np

from gr_drl_ros.core import metrics
from gr_drl_ros.core.baselines import CostConfig, CostRecognizer
from gr_drl_ros.core.recognizer import RecognizerConfig, posteriors_from_scores, score_batch
from gr_drl_ros.core.running_scores import carried
from gr_drl_ros.core.reference import REFERENCE_RECOGNIZERS
from gr_drl_ros.evaluation.conditions import Condition, standard_conditions
from gr_drl_ros.evaluation.jobs import filtered_trial
from gr_drl_ros.evaluation.trajectories import TrajectorySet
from gr_drl_ros.evaluation.tuning import fraction_indices
from sim_bridge.world_config import WorldConfig

TEMPERATURES = np.geomspace(1e-2, 1e3, 61)
#: progress weights of a mixture (Q units of progress per unit of the action measure)
WEIGHTS = (0.01, 0.03, 0.1, 0.3, 1.0, 3.0, 10.0, 30.0, 100.0, 300.0)
#: progress weights beside the cost baseline (per unit of Q, in units of log-probability)
COST_WEIGHTS = (0.003, 0.01, 0.02, 0.03, 0.05, 0.07, 0.1, 0.3, 1.0)


class Observed:
    """A trajectory set as one observation condition delivers it to the recogniser, through the
    sweep's own filter (:func:`gr_drl_ros.evaluation.jobs.filtered_trial`); no condition: every
    step, exactly as recorded (the study without ``--conditions``).

    Args:
        ts: the trajectories.
        condition: the condition, or None.
        condition_index: its place, part of the filter seed (:func:`condition_indices`).
    """

    def __init__(self, ts: TrajectorySet, condition: Optional[Condition] = None, condition_index: int = 0):
        self.ts, self.condition, self.condition_index = ts, condition, condition_index
        self._masks: dict = {}
        self._cmds: dict = {}

    def trial(self, i: int) -> tuple[Optional[np.ndarray], dict]:
        """(delivered mask or None for every step, observed ``poses``, ``ranges``, ``prev_cmds``,
        ``cmds``) of trial i; the noise is drawn again at each call (seeded: the same draws)."""
        tr = self.ts.trial(i)
        if self.condition is None:
            return None, {"poses": tr["pose"], "ranges": tr["ranges"], "prev_cmds": tr["prev_cmd"],
                          "cmds": tr["cmd"]}
        mask, arrays = filtered_trial(tr, self.condition, self.condition_index)
        self._masks[i] = mask
        self._cmds[i] = arrays["cmds"]
        return mask, arrays

    def delivered(self, i: int) -> Optional[np.ndarray]:
        """Trial i's delivery mask (None: every step)."""
        if self.condition is None:
            return None
        if i not in self._masks:
            self.trial(i)
        return self._masks[i]

    def cmds(self, i: int) -> np.ndarray:
        """Trial i's observed commands (T, 2)."""
        if self.condition is None:
            return self.ts.trial(i)["cmd"]
        if i not in self._cmds:
            self.trial(i)
        return self._cmds[i]

    @property
    def noisy(self) -> bool:
        """Whether the observed values differ from the recorded ones (not only which are delivered)."""
        return self.condition is not None and self.condition.noise != "none"


def condition_indices(conditions: Sequence[Condition]) -> list[int]:
    """Each condition's place for its filter seed: its index in :func:`standard_conditions` (so a
    scored trial sees the draws the standard sweep gives it), else one past them."""
    standard = [c.name for c in standard_conditions()]
    return [standard.index(c.name) if c.name in standard else len(standard) + k for k, c in enumerate(conditions)]


def _carried(values: np.ndarray, delivered: Optional[np.ndarray]) -> np.ndarray:
    """Per-step rows of what a recogniser of the delivered observations says: ``values`` (one row
    per delivered step) carried over the undelivered steps, zeros (a uniform posterior) before
    the first."""
    return values if delivered is None else carried(values, delivered)


class TrialScores:
    """Per-trial inputs of the posterior for one candidate on one trajectory set: the running
    score parts at every step (so a temperature or weight is a cheap re-softmax), and which
    steps were delivered (the online posterior is read there)."""

    def __init__(self, ts: TrajectorySet, parts: list[np.ndarray], delivered: Optional[list] = None):
        self.ts, self.parts = ts, parts  # parts[i]: (K_parts, T_i, G) running parts of trial i
        self.delivered = delivered if delivered is not None else [None] * len(ts)
        self.rows = [fraction_indices(ts.t[ts.offsets[i]:ts.offsets[i + 1]], ts.duration(i)).clip(0)
                     for i in range(len(ts))]


def _plain(measure: str, forgetting: float, hold_below: float) -> RecognizerConfig:
    """The running sums of ``measure`` alone: no distance or advantage term (a study fits those itself)."""
    return RecognizerConfig(measure=measure, forgetting=forgetting, hold_below=hold_below, distance_weight=0.0,
                            advantage_weight=0.0)


def running_parts(policy, ts: TrajectorySet, measure: str, beta: float,
                  grid_size: int = RecognizerConfig.action_grid, forgetting: float = 0.0,
                  step_scores: Optional[list] = None, observed: Optional[Observed] = None,
                  hold_below: float = 0.0) -> TrialScores:
    """Running scores of a GR_DRL measure per trial, split into (action part, progress part)
    for a mixture so the weight can be fitted after scoring; ``step_scores`` (one
    :func:`score_batch` result per trial, from :func:`step_scores_of`) skips the scoring;
    ``observed`` (of ``ts``) says which steps are delivered, and scores them when
    ``step_scores`` is not given; ``hold_below`` holds the running scores at the observed
    commands below it (:attr:`RecognizerConfig.hold_below`)."""
    obs = observed or Observed(ts)
    scores = step_scores if step_scores is not None else step_scores_of(policy, ts, measure, beta, grid_size, obs)
    out = []
    delivered = [obs.delivered(i) for i in range(len(ts))]
    for i, (sc, m) in enumerate(zip(scores, delivered)):
        cmds = obs.cmds(i) if hold_below else None
        if "+" in measure:
            act, prog = measure.split("+")
            ra = posteriors_from_scores(sc[:, 0], _plain(act, forgetting, hold_below), m, cmds)[0]
            rp = posteriors_from_scores(sc, replace(_plain(measure, forgetting, hold_below), progress_weight=1.0),
                                        m, cmds)[0] - ra
            out.append(np.stack([ra, rp]))
        else:
            out.append(posteriors_from_scores(sc, _plain(measure, forgetting, hold_below), m, cmds)[0][None])
    return TrialScores(ts, out, delivered)


def step_scores_of(policy, ts: TrajectorySet, measure: str, beta: float,
                   grid_size: int = RecognizerConfig.action_grid, observed: Optional[Observed] = None) -> list:
    """The per-step scores (:func:`score_batch`) of every trial, of its observed values when
    ``observed`` (of ``ts``) is given (every step is scored: the mask only says which count)."""
    obs = observed or Observed(ts)
    out = []
    for i in range(len(ts)):
        _, o = obs.trial(i)
        out.append(score_batch(policy, o["ranges"], o["poses"], o["prev_cmds"], o["cmds"], ts.goals, measure,
                               beta=beta, grid_size=grid_size))
    return out


def _pose_parts(ts: TrajectorySet, observed: Optional[Observed], scores) -> tuple[list, list]:
    """``scores`` ((K, 3) delivered poses -> (K, G), higher is better) of every trial's
    delivered observed poses, carried over the undelivered steps; and the delivery masks."""
    obs = observed or Observed(ts)
    out, masks = [], []
    for i in range(len(ts)):
        m, o = obs.trial(i)
        out.append(_carried(scores(o["poses"] if m is None else o["poses"][m]), m))
        masks.append(m)
    return out, masks


def cost_parts(world: WorldConfig, ts: TrajectorySet, progress: Optional[TrialScores] = None,
               planner: str = "fmm", observed: Optional[Observed] = None) -> TrialScores:
    """The cost baseline's cost differences per trial (negated, so that like a running score
    higher is better; fast marching, or ``planner``), with the value progress beside them when
    given; of the delivered observed poses when ``observed`` (of ``ts``) is given."""
    rec = CostRecognizer(world, ts.goals, CostConfig(planner=planner))
    costs, masks = _pose_parts(ts, observed, lambda poses: -rec.cost_differences(poses))
    out = [np.stack([c] if progress is None else [c, progress.parts[i][0]]) for i, c in enumerate(costs)]
    return TrialScores(ts, out, masks)


def geodesic_heading_parts(world: WorldConfig, ts: TrajectorySet, observed: Optional[Observed] = None) -> TrialScores:
    """The heading error against each goal's *path* direction (the steepest descent of the
    fast-marching cost-to-go at the pose; a map is needed) per trial, negated so that higher is
    better, of the delivered observed poses: ``heading`` with the map's way round obstacles
    instead of the straight line."""
    rec = CostRecognizer(world, ts.goals, CostConfig(planner="fmm"))
    h = rec.grid.resolution

    def errors(poses: np.ndarray) -> np.ndarray:
        xy = np.asarray(poses, dtype=float)[:, :2]
        dx = rec.cost_to_goals(xy + [h, 0.0]) - rec.cost_to_goals(xy - [h, 0.0])
        dy = rec.cost_to_goals(xy + [0.0, h]) - rec.cost_to_goals(xy - [0.0, h])
        way = np.arctan2(-np.nan_to_num(dy, posinf=0.0, neginf=0.0), -np.nan_to_num(dx, posinf=0.0, neginf=0.0))
        return -np.abs(np.remainder(way - np.asarray(poses, dtype=float)[:, 2:3] + np.pi, 2 * np.pi) - np.pi)

    parts, masks = _pose_parts(ts, observed, errors)
    return TrialScores(ts, [c[None] for c in parts], masks)


def reference_parts(ts: TrajectorySet, name: str, observed: Optional[Observed] = None) -> TrialScores:
    """A reference recogniser's costs of every pose per trial (negated, so that like a running
    score higher is better): the study's posterior of them over a temperature is the
    recogniser's own (uniform prior); of the delivered observed poses when ``observed`` is given."""
    rec = REFERENCE_RECOGNIZERS[name](ts.goals)
    costs, masks = _pose_parts(ts, observed, lambda poses: -rec.costs(poses))
    return TrialScores(ts, [c[None] for c in costs], masks)


def posterior(parts: np.ndarray, temperature: float, weight, sigmoid: bool, prior_mix: float = 0.0) -> np.ndarray:
    """(T, G) posteriors from running parts: part 0 over the temperature (as a Boltzmann
    sigmoid of the cost difference for the cost baseline), plus ``weight`` times part 1 (a
    sequence of weights: one per part after the first); with ``prior_mix`` of the uniform
    prior mixed in (a floor of prior_mix / G on every goal)."""
    z = parts[0] / temperature
    if sigmoid:
        z = -np.logaddexp(0.0, -z)
    for k, w in enumerate(np.atleast_1d(weight)[:parts.shape[0] - 1]):
        z = z + w * parts[k + 1]
    z = z - z.max(-1, keepdims=True)
    e = np.exp(z)
    p = e / e.sum(-1, keepdims=True)
    return p if prior_mix == 0.0 else (1.0 - prior_mix) * p + prior_mix / p.shape[-1]


def online_log_losses(sc: TrialScores, temperature: float, weight: float, sigmoid: bool,
                      prior_mixes: Sequence[float] = (0.0,)) -> np.ndarray:
    """The online log loss at each of ``prior_mixes`` (one softmax for all of them)."""
    losses = []
    for i, parts in enumerate(sc.parts):
        p = posterior(parts[:, sc.rows[i]], temperature, weight, sigmoid)[:, int(sc.ts.true_goal[i])]
        g = parts.shape[-1]
        losses.append([-np.log(np.clip((1.0 - m) * p + m / g, 1e-12, 1.0)) for m in prior_mixes])
    return np.mean(np.concatenate(losses, axis=-1), axis=-1) if losses else np.zeros(len(prior_mixes))


def online_log_loss(sc: TrialScores, temperature: float, weight: float, sigmoid: bool, prior_mix: float = 0.0) -> float:
    return float(online_log_losses(sc, temperature, weight, sigmoid, (prior_mix,))[0])


def _posterior_weight(sc: TrialScores, temperature: float, weight: float, sigmoid: bool) -> float:
    """The fitted weight in the units :func:`posterior` takes: in a GR_DRL mixture it is Q units
    of progress per unit of the action measure, so it shares the temperature."""
    if sc.parts[0].shape[0] > 1 and not sigmoid:
        return tuple(np.asarray(weight, dtype=float) / temperature) if np.ndim(weight) else weight / temperature
    return weight


def mean_log_loss(scs: Sequence[TrialScores], temperature: float, weight: float, sigmoid: bool,
                  prior_mix: float = 0.0) -> float:
    """The tuning objective: the online log loss averaged over the sets (a fitted ``weight``)."""
    return float(mean_log_losses(scs, temperature, weight, sigmoid, (prior_mix,))[0])


def mean_log_losses(scs: Sequence[TrialScores], temperature: float, weight: float, sigmoid: bool,
                    prior_mixes: Sequence[float]) -> np.ndarray:
    """:func:`mean_log_loss` at each of ``prior_mixes``."""
    return np.mean([online_log_losses(s, temperature, _posterior_weight(s, temperature, weight, sigmoid), sigmoid,
                                      prior_mixes) for s in scs], axis=0)


def fit(scs: Sequence[TrialScores], sigmoid: bool, prior_mixes: Sequence[float] = (0.0,)) -> tuple:
    """(temperature, weight, online log loss, prior_mix) minimising the pooled tuning online log
    loss (the first of equal losses)."""
    two = scs[0].parts[0].shape[0] > 1
    best = (float("inf"), 1.0, 1.0, 0.0)
    for w in ((COST_WEIGHTS if sigmoid else WEIGHTS) if two else (1.0,)):
        for t in TEMPERATURES:
            losses = mean_log_losses(scs, t, w, sigmoid, prior_mixes)
            k = int(np.argmin(losses))
            if losses[k] < best[0]:
                best = (float(losses[k]), float(t), float(w), float(prior_mixes[k]))
    return best[1], best[2], best[0], best[3]


def _rows_of(sc: TrialScores) -> tuple[np.ndarray, np.ndarray]:
    """The tuning objective's rows of one set: (N, G, K) parts at 10 %, ..., 100 % of every
    trial, and the true goal of each row (N,)."""
    x = [p[:, sc.rows[i]].transpose(1, 2, 0) for i, p in enumerate(sc.parts)]
    y = [np.full(len(sc.rows[i]), int(sc.ts.true_goal[i])) for i in range(len(sc.parts))]
    return np.concatenate(x), np.concatenate(y)


def fit_joint(scs: Sequence[TrialScores]) -> tuple[float, tuple, float]:
    """(temperature, weights of parts 1.. in units of part 0, online log loss) minimising the
    pooled tuning online log loss of ``softmax(sum_k w_k part_k)`` over non-negative weights
    (w_0 > 0): a conditional logit, convex in the weights, so the joint optimum of several
    parts, not a grid's (L-BFGS-B on parts scaled to unit spread). The temperature is 1 / w_0."""
    from scipy.optimize import minimize

    sets = [_rows_of(sc) for sc in scs]
    scale = np.concatenate([x.reshape(-1, x.shape[-1]) for x, _ in sets]).std(0)
    scale = np.where(scale > 0, scale, 1.0)
    sets = [(x / scale, y) for x, y in sets]

    def loss(w: np.ndarray) -> tuple[float, np.ndarray]:
        total, grad = 0.0, np.zeros_like(w)
        for x, y in sets:
            z = x @ w
            z = z - z.max(-1, keepdims=True)
            lse = np.log(np.exp(z).sum(-1))
            p = np.exp(z - lse[:, None])
            rows = np.arange(len(y))
            total += float(np.mean(lse - z[rows, y]))
            grad += np.mean(np.einsum("ng,ngk->nk", p, x) - x[rows, y], axis=0)
        return total / len(sets), grad / len(sets)

    k = sets[0][0].shape[-1]
    r = minimize(loss, np.full(k, 0.1), jac=True, method="L-BFGS-B", bounds=[(1e-9, None)] * k)
    w = r.x / scale
    return float(1.0 / w[0]), tuple(float(v / w[0]) for v in w[1:]), float(r.fun)


def summary(sc: TrialScores, temperature: float, weight: float, sigmoid: bool, prior_mix: float = 0.0) -> dict:
    """The metrics of the posteriors after each delivered observation (every step without a
    condition)."""
    traces = []
    w = _posterior_weight(sc, temperature, weight, sigmoid)
    for i, parts in enumerate(sc.parts):
        tr = sc.ts.trial(i)
        m = sc.delivered[i] if sc.delivered[i] is not None else slice(None)
        traces.append(metrics.Trace(tr["t"][m], posterior(parts[:, m], temperature, w, sigmoid, prior_mix),
                                    tr["true_goal"], tr["duration"]))
    return metrics.summarise(traces)
