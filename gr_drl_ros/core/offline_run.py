"""Offline runs of the recogniser over a whole trajectory, as the node would take it step by
step: the scores with every scoring setting of a :class:`RecognizerConfig`, the own-actor
check over the run, and the posteriors the node publishes. Importable from
:mod:`gr_drl_ros.core.recognizer` as well. No rclpy.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Optional

import numpy as np

from gr_drl_ros.core import own_actor
from gr_drl_ros.core.measures import score_batch
from gr_drl_ros.core.running_scores import (_log_prior, counted_steps, goal_distances, running_and_logits,
                                            softmax_posterior)
from gr_drl_ros.core.td3 import Policy

if TYPE_CHECKING:
    from gr_drl_ros.core.recognizer import RecognizerConfig


def score_batch_with(policy: Policy, scans: np.ndarray, poses: np.ndarray, prev_cmds: np.ndarray,
                     cmds: np.ndarray, goals: np.ndarray, config: RecognizerConfig,
                     precision: str = "float32") -> np.ndarray:
    """:func:`score_batch` with every scoring setting of ``config`` (measure, sigma, critic head,
    scan denoising, beta, action grid, advantage weight): the one way the offline paths (``evaluate sweep``,
    ``evaluate bag``) score, so that a setting the node takes cannot be left out of them.
    ``precision`` is how the networks run (:func:`gr_drl_ros.core.measures.score_states`),
    not a recogniser setting: the node always runs float32."""
    return score_batch(policy, scans, poses, prev_cmds, cmds, goals, config.measure, config.sigma,
                       config.critic_head, config.denoise, config.beta, config.action_grid, precision,
                       config.advantage)


def own_actor_run(policy: Policy, scans: np.ndarray, poses: np.ndarray, prev_cmds: np.ndarray, cmds: np.ndarray,
                  goals: np.ndarray, config: RecognizerConfig, counted: np.ndarray,
                  precision: str = "float32") -> Optional[tuple[np.ndarray, np.ndarray]]:
    """The own-actor check over one run (offline path; :func:`gr_drl_ros.core.own_actor.parts`):
    (P_own (T,), P(g | own actor) (T, G)), to be mixed into the run's posteriors with
    :func:`gr_drl_ros.core.own_actor.mix`; None with the check off. The actor runs only up to
    the step at which the check decides. ``counted``: the steps the running scores take
    (:func:`counted_steps`)."""
    if config.own_actor_prior == 0.0:
        return None
    goals = np.asarray(goals, dtype=np.float64).reshape(-1, 2)
    lgp = _log_prior(config.prior, len(goals))
    counted = np.asarray(counted, bool)
    sigma = config.own_actor_sigma

    def rows(block: np.ndarray) -> np.ndarray:
        return own_actor.log_density(score_batch(policy, scans[block], poses[block], prev_cmds[block], cmds[block],
                                                 goals, "likelihood", sigma, denoise=config.denoise,
                                                 precision=precision), sigma)

    weighed = own_actor.weighed(counted)
    d = own_actor.offline_log_density(rows, len(weighed), len(goals), weighed, config.own_actor_prior, lgp)
    return own_actor.parts(d, weighed, config.own_actor_prior, lgp)


def checked_posteriors(policy: Policy, step_scores: np.ndarray, scans: np.ndarray, poses: np.ndarray,
                       prev_cmds: np.ndarray, cmds: np.ndarray, goals: np.ndarray, config: RecognizerConfig,
                       delivered: Optional[np.ndarray] = None, precision: str = "float32") -> tuple:
    """The offline posteriors of one run as the node publishes them: :func:`posteriors_from_scores`
    of its step scores (the distance term of ``poses``), with the own-actor check mixed in.

    Returns:
        (running scores less the distance term (T, G), posteriors (T, G), the check's parts or None).
    """
    dist = goal_distances(poses, goals) if config.distance_weight > 0 else None
    _, running = running_and_logits(step_scores, config, delivered, cmds, dist)
    post = softmax_posterior(running, config.temperature, _log_prior(config.prior, running.shape[1]))
    own = own_actor_run(policy, scans, poses, prev_cmds, cmds, goals, config,
                        counted_steps(len(post), config, delivered, cmds), precision)
    return running, post if own is None else own_actor.mix(post, *own), own
