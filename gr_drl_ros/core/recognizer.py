"""The GR_DRL online goal recogniser (Fang et al. 2023, section 3, Algorithm 2): scoring the
observed (state, action) stream with the goal-conditioned TD3 critic/actor against every
candidate goal, running scores, and goal posteriors. No rclpy, no message types.

Observation model (the same as :class:`gr_drl_ros.training.nav_env.NavEnv` builds its states): the
observation of control step i is

- ``pose`` (x, y, yaw) and ``ranges`` (the scan) *after* the previous step,
- ``prev_cmd`` = (v, omega) applied in the previous step (the command in force before),
- ``cmd`` = (v, omega) chosen now; the action a_i is ``state.cmd_to_action(cmd)`` (actor
  units, clipped to [-1, 1]^2).

The measures themselves (``maxutil``, with ``advantage_weight`` times the ``advantage`` added
by default, ``advantage``, ``likelihood``, ``boltzmann``, the progress measures and their
mixtures), which Q they use and the soft score floor are in :mod:`gr_drl_ros.core.measures`;
this module runs them on observations and keeps the sums.

Laser noise: before pooling, each scan goes through :class:`gr_drl_ros.core.scan_denoise.ScanDenoise`
(``scan_denoise``, by default ``auto``: a median over ``scan_median_window`` beams where the
estimated noise exceeds ``scan_noise_threshold`` metres), against phantom obstacles in the sectors.

Running score and posterior: ``S_g <- (1 - forgetting) * S_g + score_g`` at every delivered
observation (``forgetting`` = 0 keeps the paper's plain sum), and
``P(g | O) = softmax((S_g - distance_weight * d_g) / temperature + log prior_g)``, d_g the
distance (m) from the last delivered observation's position to goal g (0 = off). Before any
observation the posterior is the prior (uniform by default).

Holding (``hold_below`` > 0; 0.01 by default, 0 = off): an observation whose command has both
``|v| < hold_below`` (m/s) and ``|omega| < hold_below`` (rad/s) leaves the running scores as
they are (nothing added, nothing forgotten), as an undelivered one does, so a robot standing
still keeps the posterior its motion gave; with forgetting the scores would otherwise soon be
only the critic's value of standing there. Turning in place is not held.

The own-actor check (``own_actor_prior`` > 0; 0.5 by default, 0 = off): the recogniser also
weighs whether the observed robot drives with this model's own actor, and where it does,
publishes the actor's exact answer instead of the measure's (:mod:`gr_drl_ros.core.own_actor`);
for any other robot it gives way to the measure within a few observations.

Time: the recogniser takes observations in the order it is given them. The rules on stamps
(an out-of-order message is skipped, time going back by more than ``reorder_tolerance_s``
restarts, equal stamps give one observation) are applied once, before it, by
:class:`gr_drl_ros.core.bookkeeping.Bookkeeper`, for the node and ``evaluate bag`` alike;
``reorder_tolerance_s`` is read here with the recogniser's other settings and handed to it.
Changing the goal set resets the scores.

API:

- :class:`Observation`, :class:`RecognizerConfig`, :class:`Recognizer` (online:
  ``update(obs) -> posterior``).
- :func:`score_batch` (offline: per-step scores of a trajectory, batched over time and goals)
  and :func:`posteriors_from_scores` (running scores and posteriors over time), which together
  give exactly what ``update()`` gives step by step (:mod:`gr_drl_ros.core.running_scores`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterable, Optional, Sequence

import numpy as np

from gr_drl_ros.core.measures import (ACTION_MEASURES, CRITIC_HEADS, DEFAULT_ACTION_GRID, DEFAULT_BETA,  # noqa: F401
                                      FLOORED_MEASURES, MEASURES, MIXABLE, PROGRESS_MEASURES, _q_many, action_grid,
                                      floor_scores, measure_parts, resolve_head, score_batch, score_states)
from gr_drl_ros.core import own_actor
from gr_drl_ros.core.observation import Observation, observations_to_arrays  # noqa: F401
# the running sums shared with the offline path, importable from here as before they moved
from gr_drl_ros.core.running_scores import (_log_prior, _replace_floor, combine, counted_steps,  # noqa: F401
                                            delivered_step_scores, distance_term, goal_distances, held,
                                            posteriors_from_scores, running_and_logits, softmax_posterior)
from gr_drl_ros.core.scan_denoise import ScanDenoise
from gr_drl_ros.core.small_batch import MEASURES as SMALL_BATCH_MEASURES, SmallBatchNets, likelihood_scores
from gr_drl_ros.core.state import StateSpec, build_states, cmd_to_action, laser_sectors
from gr_drl_ros.core.td3 import Policy
# the offline runs of a whole trajectory, importable from here as before they moved
from gr_drl_ros.core.offline_run import checked_posteriors, own_actor_run, score_batch_with  # noqa: F401,E402


@dataclass(frozen=True)
class RecognizerConfig:
    """How observations are scored and turned into posteriors.

    Attributes:
        measure: ``maxutil`` (default: the critic's Q at the observed action, the paper's
            measure, here with ``forgetting``), ``boltzmann``, ``likelihood``, ``advantage``,
            ``progress``, ``progress_facing`` or a mixture ``A+B`` such as
            ``boltzmann+progress_facing`` (:data:`MEASURES`); see the module docstring.
        temperature: Boltzmann temperature of the posterior, > 0, in units of the measure;
            it changes no argmax, only how sure the posterior is. The defaults of temperature,
            ``forgetting`` and ``hold_below`` are the values fitted once for the default measure
            and the shipped critic, on pooled tuning drivers in training-family layouts under the
            sweep's tuning conditions, sparse and noisy ones included (``measures_study
            --tune-agent ... --conditions ... --hold ...``, docs/critic_study.md "Round 4" and
            "Round 6"); never on an evaluation map or agent. Those of ``beta`` and
            ``action_grid`` are the fit of ``boltzmann``, ``progress_weight``'s that of
            ``boltzmann+progress_facing``;
            :data:`FITTED_SETTINGS` has every measure's with the plain sum, and
            :func:`fitted_config` builds them.
        prior: None (uniform) or one positive weight per goal (normalised here).
        forgetting: in [0, 1): fraction of the running score forgotten at each update
            (0 = the paper's plain sum; > 0 weights the latest observations most, so the
            estimate follows what the robot does now).
        sigma: > 0, width of the action likelihood in actor units (``likelihood`` only).
        critic_head: ``auto`` (default: min(Q1, Q2) for maxutil, Q1 for advantage), ``q1`` or ``min``.
        reorder_tolerance_s: >= 0, the bookkeeper's reorder tolerance; see "Time" in the module
            docstring.
        scan_denoise: ``auto`` (default), ``median`` or ``none``; see "Laser noise" in the
            module docstring and :mod:`gr_drl_ros.core.scan_denoise`.
        scan_median_window: odd number of beams in the median, >= 3.
        scan_noise_threshold: metres of estimated per-beam noise above which ``auto`` filters.
        score_floor: >= 0, soft floor -F on each observation's score (0 = off, the default;
            ``maxutil`` ignores it); see "Robust scores" in the module docstring.
        beta: > 0, rationality of the ``boltzmann`` action model, per unit of Q.
        action_grid: >= 2, points per action dimension of the ``boltzmann`` normaliser
            (``action_grid`` ** 2 actions over [-1, 1]^2).
        progress_weight: >= 0, weight of the progress part of a mixture ``A+B``.
        own_actor_prior: in [0, 1), prior probability that the observed robot drives with this
            model's own actor (0 = no own-actor check); see "The own-actor check" in the
            module docstring.
        own_actor_sigma: > 0, width of the own actor's command model, actor units.
        hold_below: >= 0, command magnitude (m/s and rad/s) below which an observation is
            held (0 = off); see "Holding" in the module docstring.
        distance_weight: >= 0, measure units per metre of distance to a goal taken off its
            running score in the posterior (0 = off; docs/critic_study.md "Round 9").
        advantage_weight: >= 0, times Q1's advantage Q1(s, a) - Q1(s, mu(s)) added to each
            observation's score of ``maxutil`` (0 = the paper's Q alone; the other measures ignore
            it; docs/critic_study.md "Round 11").
    """

    measure: str = "maxutil"
    temperature: float = 26.3
    prior: Optional[tuple] = None
    forgetting: float = 0.3
    sigma: float = 0.3
    critic_head: str = "auto"
    reorder_tolerance_s: float = 0.5
    scan_denoise: str = "auto"
    scan_median_window: int = 9
    scan_noise_threshold: float = 0.05
    score_floor: float = 0.0
    beta: float = DEFAULT_BETA
    action_grid: int = DEFAULT_ACTION_GRID
    progress_weight: float = 0.1
    hold_below: float = 0.01
    own_actor_prior: float = 0.5
    own_actor_sigma: float = 0.05
    distance_weight: float = 11.4
    advantage_weight: float = 0.73

    def __post_init__(self):
        measure_parts(self.measure)  # validates the name
        if not (math.isfinite(self.beta) and self.beta > 0):
            raise ValueError(f"beta={self.beta!r} must be a finite number > 0")
        if isinstance(self.action_grid, bool) or not isinstance(self.action_grid, (int, np.integer)) \
                or self.action_grid < 2:
            raise ValueError(f"action_grid={self.action_grid!r} must be an integer >= 2")
        if not (math.isfinite(self.progress_weight) and self.progress_weight >= 0):
            raise ValueError(f"progress_weight={self.progress_weight!r} must be a finite number >= 0")
        if not (math.isfinite(self.temperature) and self.temperature > 0):
            raise ValueError(f"temperature={self.temperature!r} must be a finite number > 0")
        if not (math.isfinite(self.forgetting) and 0.0 <= self.forgetting < 1.0):
            raise ValueError(f"forgetting={self.forgetting!r} must be in [0, 1)")
        if not (math.isfinite(self.sigma) and self.sigma > 0):
            raise ValueError(f"sigma={self.sigma!r} must be a finite number > 0")
        if self.critic_head not in CRITIC_HEADS:
            raise ValueError(f"critic_head '{self.critic_head}' is not one of {', '.join(CRITIC_HEADS)}")
        if not (math.isfinite(self.reorder_tolerance_s) and self.reorder_tolerance_s >= 0):
            raise ValueError(f"reorder_tolerance_s={self.reorder_tolerance_s!r} must be >= 0")
        for name in ("hold_below", "distance_weight", "advantage_weight"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) >= 0):
                raise ValueError(f"{name}={getattr(self, name)!r} must be a finite number >= 0 (0 = off)")
        if not (math.isfinite(self.own_actor_prior) and 0.0 <= self.own_actor_prior < 1.0):
            raise ValueError(f"own_actor_prior={self.own_actor_prior!r} must be in [0, 1) (0 = no own-actor check)")
        if not (math.isfinite(self.own_actor_sigma) and self.own_actor_sigma > 0):
            raise ValueError(f"own_actor_sigma={self.own_actor_sigma!r} must be a finite number > 0")
        if not (math.isfinite(self.score_floor) and self.score_floor >= 0):
            raise ValueError(f"score_floor={self.score_floor!r} must be a finite number >= 0 (0 = off)")
        self.denoise  # validates the three scan_* fields
        if self.prior is not None:
            p = np.asarray(self.prior, dtype=np.float64)
            if p.ndim != 1 or p.size == 0 or not np.all(np.isfinite(p)) or np.any(p <= 0):
                raise ValueError(f"prior={tuple(np.ravel(p).tolist())} must be positive finite weights, one per goal")
            object.__setattr__(self, "prior", tuple(float(x) for x in p))

    @property
    def floor(self) -> float:
        """The score floor in force: ``score_floor``, or 0 for a measure that ignores it."""
        return self.score_floor if measure_parts(self.measure)[0] in FLOORED_MEASURES else 0.0

    @property
    def advantage(self) -> float:
        """The advantage weight in force: ``advantage_weight`` for ``maxutil``, else 0."""
        return self.advantage_weight if self.measure == "maxutil" else 0.0

    @property
    def scoring(self) -> tuple:
        """The settings that make the per-observation scores (a change restarts the sums)."""
        return (self.measure, self.critic_head, self.sigma, self.denoise, self.floor, self.beta,
                self.action_grid, self.progress_weight, self.own_actor_prior, self.own_actor_sigma,
                self.advantage)

    @property
    def denoise(self) -> ScanDenoise:
        """The scan denoiser these settings describe."""
        return ScanDenoise(self.scan_denoise, self.scan_median_window, self.scan_noise_threshold)


#: the settings fitted once per measure for the shipped model with the paper's plain running
#: sum (forgetting 0): pooled tuning drivers in training-family layouts, the lowest online log
#: loss (``measures_study --tune-agent ...``, docs/critic_study.md "Round 3"). The node's
#: defaults (:class:`RecognizerConfig`) are the best fit of all, forgetting included, under the
#: sweep's tuning conditions (sparse, outages and noise as well as clean; "Round 4"), with
#: holding ("Round 6"): ``maxutil``, forgetting 0.3, hold_below 0.01, and, fitted jointly ("Round 11"),
#: temperature 26.3, advantage_weight 0.73 and distance_weight 11.4.
#: On clean trials alone forgetting 0.7 fits best, and loses the noisy ones.
FITTED_SETTINGS = {
    "maxutil": {"temperature": 316.0},
    "boltzmann": {"temperature": 5.62, "beta": DEFAULT_BETA, "action_grid": DEFAULT_ACTION_GRID},
    "advantage": {"temperature": 82.5},
    "likelihood": {"temperature": 147.0},
}


def fitted_config(measure: str, **overrides) -> RecognizerConfig:
    """``measure`` as fitted (:data:`FITTED_SETTINGS`): plain sum, no hold, advantage, distance or own-actor check."""
    return RecognizerConfig(**{"measure": measure, "forgetting": 0.0, "hold_below": 0.0, "own_actor_prior": 0.0,
                               "distance_weight": 0.0, "advantage_weight": 0.0, **FITTED_SETTINGS.get(measure, {}),
                               **overrides})


def check_goals(goals, goal_ids: Optional[Sequence[str]] = None) -> tuple[np.ndarray, list[str]]:
    """Validate a candidate goal set.

    Args:
        goals: (G, 2) positions (anything array-like).
        goal_ids: G names, or None for ``G1..GG``.
    Returns:
        goals as float64 (G, 2) and the id list.
    Raises:
        ValueError: empty, wrong shape, non-finite, duplicated positions or ids.
    """
    g = np.asarray(goals, dtype=np.float64)
    if g.size == 0:
        raise ValueError("the candidate goal set is empty")
    if g.ndim != 2 or g.shape[1] != 2:
        raise ValueError(f"candidate goals have shape {g.shape}, expected (G, 2)")
    if not np.all(np.isfinite(g)):
        bad = int(np.flatnonzero(~np.all(np.isfinite(g), axis=1))[0])
        raise ValueError(f"candidate goal {bad} = {tuple(g[bad].tolist())} is not finite")
    ids = [f"G{i + 1}" for i in range(len(g))] if goal_ids is None else [str(x) for x in goal_ids]
    if len(ids) != len(g):
        raise ValueError(f"{len(ids)} goal ids for {len(g)} goals")
    if len(set(ids)) != len(ids):
        raise ValueError(f"goal ids {ids} contain duplicates")
    if len(g) > 1:  # nearest neighbours by a k-d tree: memory linear in G (no G x G matrix)
        from scipy.spatial import cKDTree

        d, nn = cKDTree(g).query(g, k=2)
        i = int(np.argmin(d[:, 1]))
        if d[i, 1] < 1e-6:
            other = int(nn[i, 1]) if int(nn[i, 1]) != i else int(nn[i, 0])  # ties list either first
            i, j = sorted((i, other))
            raise ValueError(f"candidate goals {ids[i]} and {ids[j]} are at the same position {tuple(g[i].tolist())}")
    return g, ids


class Recognizer:
    """Online goal recogniser: ``update(observation) -> posterior`` (Algorithm 2).

    Args:
        policy: the loaded TD3 model (:func:`gr_drl_ros.core.td3.load_policy`).
        goals: (G, 2) candidate goal positions.
        cfg: measure, temperature, prior, forgetting, ...
        goal_ids: G names (default ``G1..GG``).
    Raises:
        ValueError: a bad goal set (see :func:`check_goals`) or a prior of the wrong length.
    """

    def __init__(self, policy: Policy, goals, cfg: RecognizerConfig = RecognizerConfig(),
                 goal_ids: Optional[Sequence[str]] = None):
        self.policy = policy
        self.spec: StateSpec = policy.spec
        self._cfg = cfg
        self._denoise = cfg.denoise  # built once, not per observation
        self._last_filtered = False
        self._nets = SmallBatchNets(policy) if SmallBatchNets.fits(policy) else None  # numpy passes
        self._n_prepared = 0
        self.reset(goals, goal_ids)

    # ---- state ----------------------------------------------------------------------------

    @property
    def cfg(self) -> RecognizerConfig:
        return self._cfg

    @property
    def goals(self) -> np.ndarray:
        """(G, 2) candidate goals (a copy)."""
        return self._goals.copy()

    @property
    def goal_ids(self) -> list[str]:
        return list(self._ids)

    @property
    def scores(self) -> np.ndarray:
        """(G,) running score per goal (sum of the measure over delivered observations)."""
        return self._scores.copy()

    @property
    def last_step_scores(self) -> np.ndarray:
        """(G,) the score the last observation added (after ``score_floor``; zeros after a reset)."""
        return self._last_step.copy()

    @property
    def posterior(self) -> np.ndarray:
        """(G,) current posterior, finite, sums to 1."""
        logits = self._scores - self._cfg.distance_weight * self._dist
        return self._own.mix(softmax_posterior(logits, self._cfg.temperature, self._log_prior))

    @property
    def own_actor_probability(self) -> float:
        """P(the observed robot drives with this model's own actor) now (0 with the check off
        or decided against; see "The own-actor check" in the module docstring)."""
        return self._own.p_own

    @property
    def best(self) -> int:
        """Index of the most likely goal."""
        return int(np.argmax(self.posterior))

    @property
    def last_scan_filtered(self) -> bool:
        """Whether the scan of the last scored observation was median-filtered (see
        :class:`gr_drl_ros.core.scan_denoise.ScanDenoise`)."""
        return self._last_filtered

    @property
    def n_updates(self) -> int:
        """Observations taken since the last reset."""
        return self._n

    @property
    def last_time(self) -> Optional[float]:
        """Time of the last observation taken, None after a reset."""
        return self._last_t

    def reset(self, goals=None, goal_ids: Optional[Sequence[str]] = None) -> None:
        """Forget all observations; optionally install a new goal set (validated first, so a
        bad set raises and leaves the recogniser as it was)."""
        if goals is not None:
            g, ids = check_goals(goals, goal_ids)
            lp = _log_prior(self._cfg.prior, len(g))
            self._goals, self._ids, self._log_prior = g, ids, lp
        self._scores = np.zeros(len(self._goals))
        self._dist = np.zeros(len(self._goals))  # goal distances at the last observation taken
        self._last_step = np.zeros(len(self._goals))
        self._own = own_actor.OwnActorCheck(self._cfg.own_actor_prior, self._log_prior)
        self._n = 0
        self._last_t: Optional[float] = None
        self._last_v: Optional[np.ndarray] = None  # V of the last observation (progress measures)
        self._prepared: Optional[tuple] = None  # see prepare()

    def set_goals(self, goals, goal_ids: Optional[Sequence[str]] = None) -> bool:
        """Install a goal set; resets only if it differs from the current one. Returns whether it did."""
        g, ids = check_goals(goals, goal_ids)
        if g.shape == self._goals.shape and np.array_equal(g, self._goals) and ids == self._ids:
            return False
        self.reset(g, ids)
        return True

    def configure(self, cfg: RecognizerConfig) -> None:
        """Install a new config; the running scores restart when a setting of the scores
        changes (:attr:`RecognizerConfig.scoring`: measure, critic head, sigma, scan denoising,
        score floor, beta, action grid, progress weight; old scores are in other units or on
        other states), otherwise they are kept."""
        lp = _log_prior(cfg.prior, len(self._goals))
        old = self._cfg
        self._cfg, self._log_prior, self._denoise = cfg, lp, cfg.denoise
        self._own.set_log_goal_prior(lp)
        self._prepared = None
        if cfg.scoring != old.scoring:
            self.reset()

    # ---- the update -----------------------------------------------------------------------

    def prepare(self, pose, ranges, prev_cmd) -> bool:
        """Do ahead the part of the next update that its command does not enter (a node calls
        this when odometry and scan of a step are in, before the command): the scan's
        denoising and sectors, the states, and for the measures of
        :mod:`gr_drl_ros.core.small_batch` the networks up to where the action enters. An
        update whose pose, scan and previous command are these then takes it from there,
        with the same result to the bit; any other update ignores it. Returns whether it was
        done (not for the other measures, nor for an observation that cannot be scored)."""
        c = self._cfg
        if self._nets is None or c.measure not in SMALL_BATCH_MEASURES:
            return False
        obs = Observation(0.0, tuple(pose), ranges, tuple(prev_cmd), (0.0, 0.0))
        try:
            obs.validate(self.spec)
        except ValueError:
            return False
        filtered, states = self._states(obs)
        heads = self._nets.heads(c.measure, resolve_head(c.measure, c.critic_head), self._own.active,
                                 c.advantage > 0.0)
        z = self._nets.state_pass(states, heads)
        self._prepared = (obs, filtered, states, heads, self._nets.version(), z)
        return True

    @property
    def prepared_updates(self) -> int:
        """Updates since this recogniser was made that took their first part from :meth:`prepare`."""
        return self._n_prepared

    def _states(self, obs: Observation) -> tuple:
        """(whether the scan was median-filtered, the (G, dim) goal-relative states) of ``obs``'s
        pose, scan and previous command."""
        ranges, filtered = self._denoise.apply_with_mask(np.asarray(obs.ranges, dtype=np.float64))
        states = build_states(laser_sectors(ranges, self.spec), np.asarray(obs.pose, dtype=np.float64),
                              np.asarray(obs.prev_cmd, dtype=np.float64), self._goals, self.spec)
        return bool(filtered), states

    def _take_prepared(self, obs: Observation, heads: tuple) -> Optional[tuple]:
        """(filtered, states, state pass) of :meth:`prepare` if it was for ``obs``'s state with
        these heads and weights, else None."""
        p, self._prepared = self._prepared, None
        if p is None or p[3] != heads or p[4] != self._nets.version():
            return None
        o = p[0]
        same = o.pose == tuple(obs.pose) and o.prev_cmd == tuple(obs.prev_cmd) and \
            (o.ranges is obs.ranges or np.array_equal(np.asarray(o.ranges), np.asarray(obs.ranges)))
        return (p[1], p[2], p[5]) if same else None

    def _parts(self, obs: Observation) -> tuple:
        """(action part (G,), V (G,) or None, the states (G, dim), the action, the actor's
        actions (G, 2) where the pass computed them for the own-actor check, else None) of one
        observation (one batched pass; numpy's for the measures of
        :mod:`gr_drl_ros.core.small_batch`)."""
        obs.validate(self.spec)
        c = self._cfg
        action = cmd_to_action(np.asarray(obs.cmd, dtype=np.float64), self.spec)
        small = self._nets is not None and c.measure in SMALL_BATCH_MEASURES
        head = resolve_head(c.measure, c.critic_head)
        adv = c.advantage
        ahead = self._take_prepared(obs, self._nets.heads(c.measure, head, self._own.active, adv > 0.0)) \
            if small else None
        if ahead is not None:
            self._last_filtered, states, z = ahead
            self._n_prepared += 1
            act, mu = self._nets.scores(states, action, c.measure, c.sigma, head, self._own.active, z, adv)
            return act, None, states, action, mu
        self._last_filtered, states = self._states(obs)
        if small:
            act, mu = self._nets.scores(states, action, c.measure, c.sigma, head, self._own.active, None, adv)
            return act, None, states, action, mu
        out = score_states(self.policy, states, action, c.measure, c.sigma, c.critic_head, c.beta, c.action_grid,
                           advantage_weight=adv)
        if out.ndim == 1:
            return out, None, states, action, None
        return out[0], out[1], states, action, None

    def _progress(self, v: Optional[np.ndarray]) -> np.ndarray:
        if v is None or self._last_v is None:
            return np.zeros(len(self._goals))
        return v - self._last_v

    def _holds(self, obs: Observation) -> bool:
        """Whether ``obs`` (validated first) is held (``hold_below``)."""
        if self._cfg.hold_below == 0.0:
            return False
        obs.validate(self.spec)
        return bool(held(np.asarray(obs.cmd, dtype=np.float64)[None], self._cfg.hold_below)[0])

    def step_scores(self, obs: Observation) -> np.ndarray:
        """(G,) scores of one observation for every goal (one batched pass), without updating:
        the action measure, and for a progress measure the progress since the last observation
        taken (0 for the first), weighted as in :func:`combine`; before ``score_floor``."""
        act, v, _, _, _ = self._parts(obs)
        if v is None:
            return act
        return combine(act, self._progress(v), _replace_floor(self._cfg))

    def update(self, obs: Observation) -> np.ndarray:
        """Take one observation and return the posterior (G,).

        Observations are taken in the order given, whatever their times: the rules on stamps
        (out of order, time going back, equal stamps) belong to whoever orders the stream,
        :class:`gr_drl_ros.core.bookkeeping.Bookkeeper` for the node and ``evaluate bag``.

        A held observation (``hold_below``) is checked and counted but not scored: the running
        scores, and for a progress measure the value progress is measured from, stay as they
        are, as offline at a step that is not delivered.

        Raises:
            ValueError: the observation cannot be scored (non-finite pose/commands, wrong beam
                count); the recogniser is unchanged.
        """
        if self._holds(obs):
            self._dist = goal_distances(np.asarray(obs.pose, dtype=np.float64)[None], self._goals)[0]
            self._last_step = np.zeros(len(self._goals))
            self._n += 1
            self._last_t = float(obs.t)
            return self.posterior
        act, v, states, action, mu = self._parts(obs)
        x = floor_scores(act, self._cfg.floor) if v is None else combine(act, self._progress(v), self._cfg)
        if self._own.active:
            sigma = self._cfg.own_actor_sigma
            lik = score_states(self.policy, states, action, "likelihood", sigma) if mu is None else \
                likelihood_scores(action, mu, sigma)
            self._own.add(own_actor.log_density(lik, sigma))
        self._own.counted()
        self._last_v = v
        self._scores = (1.0 - self._cfg.forgetting) * self._scores + x
        self._dist = goal_distances(np.asarray(obs.pose, dtype=np.float64)[None], self._goals)[0]
        self._last_step = x
        self._n += 1
        self._last_t = float(obs.t)
        return self.posterior

