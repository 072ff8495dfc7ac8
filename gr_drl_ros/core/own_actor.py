"""The own-actor check: is the observed robot driving with this model's own actor?

A recogniser that watches the very policy it was trained with can do better than any measure
made for other robots: the actor tells exactly what that robot commands for each goal. The
check weighs two models of the observed commands a (actor units, :func:`cmd_to_action`):

- *own actor*: a ~ N(mu(s, g), sigma^2 I) for the goal g it drives to (``own_actor_sigma``);
- *another robot*: a uniform over the actor's square [-1, 1]^2 (log density ``-log 4``).

After the counted observations 1..t of a run (delivered, not held: the ones the running
scores take), the log-odds of the own actor are

    L_t = logit(own_actor_prior) + log sum_g prior_g prod_i N(a_i; mu(s_i^g), sigma^2)
          + t log 4,

P_own = sigmoid(L_t), and the posterior is P_own * P(g | a_1..t, own actor) + (1 - P_own) * the
measure's posterior, with P(g | a_1..t, own actor) = Bayes' rule on the Gaussian (no
temperature). So the measure's posterior is what the node publishes for any robot whose
commands leave the actor's by more than a few sigma, and the actor's exact answer for a robot
that drives with it. The first counted observation of a run is not weighed: its ``prev_cmd``
(part of the actor's state) is not known when the recogniser joins a drive under way (the
bookkeeper assumes (0, 0) after every restart), so the actor's command there can be wrong for
the very robot it is. Once L_t falls below :data:`DECIDED` (-40: P_own below 4e-18) the check
has decided for the rest of the run: P_own is 0 from then on and no actor pass is run any more,
online and offline alike; for robots other than the actor that happens within a few
observations. ``own_actor_prior`` 0 turns the check off.

``own_actor_sigma`` (0.05 actor units, 2.5 % of each command's range) is a stated choice, not a
fit: the actor's commands recomputed from the same observation agree to float precision, so a
robot whose commands stay within a few hundredths of them for its whole drive is that actor;
noise on the observed state moves mu(s) by more, and the check then gives way to the measure.
No rclpy.
"""

from __future__ import annotations

import math
from typing import Optional

import numpy as np
from scipy.special import expit

#: log density of the other-robot model: commands uniform over the actor's [-1, 1]^2
OTHER_LOG_DENSITY = -math.log(4.0)
#: log-odds below which the check has decided against the own actor for the rest of the run
DECIDED = -40.0
#: counted observations per actor pass of the offline path, doubling until the check decides
_FIRST_BLOCK = 16


def log_density(likelihood_scores: np.ndarray, sigma: float) -> np.ndarray:
    """Per-goal log N(a; mu, sigma^2 I) (2-D) from the ``likelihood`` measure's scores
    -|a - mu|^2 / (2 sigma^2) at that sigma."""
    return np.asarray(likelihood_scores, dtype=np.float64) - math.log(2.0 * math.pi * sigma * sigma)


def _logsumexp(x: np.ndarray) -> np.ndarray:
    """log sum exp over the last axis, for finite x (a plain numpy form: scipy's general one
    costs about 0.1 ms a call, a tenth of the node's update budget)."""
    m = np.max(x, axis=-1, keepdims=True)
    return (m + np.log(np.sum(np.exp(x - m), axis=-1, keepdims=True)))[..., 0]


def _log_odds(cum: np.ndarray, n: np.ndarray, prior: float, log_goal_prior: np.ndarray) -> np.ndarray:
    return math.log(prior / (1.0 - prior)) + _logsumexp(cum + log_goal_prior) - n * OTHER_LOG_DENSITY


def weighed(counted: np.ndarray) -> np.ndarray:
    """(T,) bool: the steps the check weighs, the counted ones but the run's first."""
    out = np.array(counted, dtype=bool)
    first = np.flatnonzero(out)[:1]
    out[first] = False
    return out


def _goal_posterior(cum: np.ndarray, log_goal_prior: np.ndarray) -> np.ndarray:
    """P(g | the commands so far, own actor): Bayes' rule on the summed log densities, over the
    last axis."""
    z = cum + log_goal_prior
    p = np.exp(z - z.max(axis=-1, keepdims=True))
    return p / p.sum(axis=-1, keepdims=True)


def parts(step_log_density: np.ndarray, counted: np.ndarray, prior: float,
          log_goal_prior: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The check over one run (offline path).

    Args:
        step_log_density: (T, G) :func:`log_density` of each step (rows not counted, and rows
            after the check decided, are not read).
        counted: (T,) bool, the steps the check weighs (:func:`weighed`).
        prior: ``own_actor_prior`` in (0, 1).
        log_goal_prior: (G,) log prior over the goals.
    Returns:
        (P_own (T,), P(g | own actor) (T, G)) after each step; P_own is 0 from the step at
        which the check decided on (and the second part is then not to be used).
    """
    d = np.where(np.asarray(counted, bool)[:, None], step_log_density, 0.0)
    cum = np.cumsum(d, axis=0)
    n = np.cumsum(counted)
    lo = _log_odds(cum, n, prior, log_goal_prior)
    w = expit(lo)
    below = np.flatnonzero(np.asarray(counted, bool) & (lo < DECIDED))
    if len(below):
        w[below[0]:] = 0.0
    return w, _goal_posterior(cum, log_goal_prior)


def mix(posterior: np.ndarray, p_own: np.ndarray, goal_posterior_own: np.ndarray) -> np.ndarray:
    """P_own * P(g | own actor) + (1 - P_own) * the measure's posterior, row by row."""
    w = np.asarray(p_own, dtype=np.float64)[..., None]
    out = (1.0 - w) * posterior
    on = w[..., 0] > 0.0
    out[on] += w[on] * goal_posterior_own[on]
    return out


def decided_at(step_log_density: np.ndarray, counted: np.ndarray, prior: float,
               log_goal_prior: np.ndarray) -> Optional[int]:
    """The step at which the check decides against the own actor, None if it does not."""
    w, _ = parts(step_log_density, counted, prior, log_goal_prior)
    off = np.flatnonzero(np.asarray(counted, bool) & (w == 0.0))
    return int(off[0]) if len(off) else None


def offline_log_density(score_rows, T: int, G: int, counted: np.ndarray, prior: float,
                        log_goal_prior: np.ndarray) -> np.ndarray:
    """(T, G) :func:`log_density` of a run's counted steps, from ``score_rows(rows)`` (the
    ``likelihood`` log densities of those rows), computed in blocks of counted steps that
    double in size and no further than the step at which the check decides (zeros after it,
    and at steps not counted): the actor runs on a few steps of a robot that is not it."""
    out = np.zeros((T, G))
    rows = np.flatnonzero(counted)
    done, size = 0, _FIRST_BLOCK
    while done < len(rows):
        block = rows[done:done + size]
        out[block] = score_rows(block)
        done += len(block)
        size *= 2
        at = decided_at(out[:block[-1] + 1], counted[:block[-1] + 1], prior, log_goal_prior)
        if at is not None:
            out[at + 1:] = 0.0
            break
    return out


class OwnActorCheck:
    """The check's state for the online recogniser, one counted observation at a time; equal to
    :func:`parts` over the same observations."""

    def __init__(self, prior: float, log_goal_prior: np.ndarray):
        self.prior, self.log_goal_prior = float(prior), np.asarray(log_goal_prior, dtype=np.float64)
        self.reset()

    def reset(self) -> None:
        G = len(self.log_goal_prior)
        self._cum, self._n, self._decided = np.zeros(G), 0, self.prior == 0.0
        self._first_seen = False  # the run's first counted observation is not weighed
        self._lo = None if self._decided else float(_log_odds(self._cum, np.asarray(0), self.prior,
                                                              self.log_goal_prior))

    def set_log_goal_prior(self, log_goal_prior: np.ndarray) -> None:
        """A new prior over the goals (the sums are kept, as the measure's are)."""
        self.log_goal_prior = np.asarray(log_goal_prior, dtype=np.float64)
        if not self._decided:
            self._lo = float(_log_odds(self._cum, np.asarray(self._n), self.prior, self.log_goal_prior))

    @property
    def active(self) -> bool:
        """Whether the next counted observation needs the actor (the check is on, undecided, and
        past the run's first counted observation); call :meth:`counted` for every counted one."""
        return not self._decided and self._first_seen

    def counted(self) -> None:
        """A counted observation went by (the first of a run is not weighed)."""
        self._first_seen = True

    def add(self, step_log_density: np.ndarray) -> None:
        """Take a counted observation's (G,) :func:`log_density`."""
        if self._decided:
            return
        self._cum = self._cum + np.asarray(step_log_density, dtype=np.float64)
        self._n += 1
        self._lo = float(_log_odds(self._cum, np.asarray(self._n), self.prior, self.log_goal_prior))
        if self._lo < DECIDED:
            self._decided = True

    @property
    def p_own(self) -> float:
        """P(the robot drives with the own actor) now (0 once decided, or with the check off)."""
        if self._decided:
            return 0.0
        return float(expit(self._lo))

    def mix(self, posterior: np.ndarray) -> np.ndarray:
        """The published posterior from the measure's (G,)."""
        w = self.p_own
        if w == 0.0:
            return posterior
        return (1.0 - w) * posterior + w * _goal_posterior(self._cum, self.log_goal_prior)
