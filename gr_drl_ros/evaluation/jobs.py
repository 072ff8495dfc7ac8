"""The sweep's worker jobs: what each recogniser says over the cached trials of one world.

A job is a frozen, picklable description: a :class:`WorldSetup` (the world's trajectory file,
candidate goals, model and every recogniser's configuration) plus the condition. The worker
process keeps what is expensive to rebuild (the trajectory set, the policy, the cost
recognisers' distance fields, the clean scores) in a per-process cache, so that the jobs of one
world share them. The cost baselines and the two reference recognisers (``nearest``,
``heading``) see only the delivered poses, and share one path (:class:`PoseScorer`). Two kinds
of job:

- :func:`run_condition_job`: the metrics of every recogniser under one condition (and the
  posterior curves of a few trials for the plots);
- :func:`run_tuning_job`: the temperature objective over each recogniser's grid
  (:mod:`gr_drl_ros.evaluation.tuning`) under one condition of the tuning trials.

No rclpy.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Callable, NamedTuple, Optional

import numpy as np

from gr_drl_ros.core.reference import REFERENCE_RECOGNIZERS
from gr_drl_ros.evaluation.conditions import Condition, filter_seed
from gr_drl_ros.evaluation.tuning import GridLoss, fraction_indices, grid_losses, temperature_grid

if TYPE_CHECKING:
    from gr_drl_ros.core.baselines import CostConfig

#: the GR_DRL recognisers the sweep runs: the node's default (``maxutil`` with forgetting and hold, the
#: best fit of all), then each measure with its fitted settings and the plain sum
#: (:data:`gr_drl_ros.core.recognizer.FITTED_SETTINGS`): the paper's, two actor-based ones and
#: the Boltzmann action model
GRDRL_MEASURES = ("default", "maxutil", "advantage", "likelihood", "boltzmann")
#: the temperatures of the map-based baselines and the floors, fitted once like the GR_DRL
#: settings (pooled tuning drivers in training-family layouts, docs/critic_study.md "Round 3")
FITTED_TEMPERATURES = {"cost": 0.261, "cost_fmm": 0.215, "nearest": 0.825, "heading": 0.316}
#: cost-based baselines and their planner: "cost" on Masters and Sardina's 8-connected grid,
#: "cost_fmm" on the fast-marching (direction-free) distance
COST_PLANNERS = {"cost": "dijkstra8", "cost_fmm": "fmm"}
#: the two floors of every table (:mod:`gr_drl_ros.core.reference`): the goal nearest the current
#: position, and the goal the robot is heading at
REFERENCES = tuple(REFERENCE_RECOGNIZERS)
RECOGNIZERS = GRDRL_MEASURES + tuple(COST_PLANNERS) + REFERENCES


def grdrl_config(name: str, **overrides):
    """The configuration a GR_DRL recogniser of the sweep runs with: the node's defaults for
    ``default``, else the measure's fitted settings; then ``overrides``."""
    from gr_drl_ros.core.recognizer import RecognizerConfig, fitted_config

    return RecognizerConfig(**overrides) if name == "default" else fitted_config(name, **overrides)


#: the recognisers that see only the delivered poses (no scans, no commands, no policy)
POSE_RECOGNIZERS = tuple(COST_PLANNERS) + REFERENCES
#: trials whose posterior curves are kept for the plots (indices into the sweep's trials)
CURVE_TRIALS = 4


@dataclass(frozen=True)
class WorldSetup:
    """Everything a worker needs to evaluate the trials of one world."""

    world_key: str  #: the world's name in the sweep
    trajectories: str  #: the trajectory set's cache file
    world_source: str  #: the world's YAML file (the cost recognisers' map)
    model: str  #: the recogniser's checkpoint
    goals: tuple  #: ((x, y), ...) candidate goals
    grdrl: tuple = ()  #: ((measure, RecognizerConfig), ...)
    costs: tuple = ()  #: ((cost recogniser name, CostConfig), ...)
    references: tuple = ()  #: ((reference recogniser name, ReferenceConfig), ...)

    @property
    def configs(self) -> dict:
        """Every recogniser's configuration by name, GR_DRL measures first, references last."""
        return dict(self.grdrl) | dict(self.costs) | dict(self.references)

    def describe(self, name: str) -> dict:
        """A recogniser's kind and configuration, as the sweep's JSON records it."""
        kind = "gr_drl" if name in dict(self.grdrl) else "cost" if name in dict(self.costs) else "reference"
        return {"kind": kind, **asdict(self.configs[name])}


@dataclass(frozen=True)
class ConditionJob:
    """The metrics of ``recognizers`` on one world's trials under one condition."""

    setup: WorldSetup
    condition: Condition
    condition_index: int  #: the condition's place in the sweep (part of the filter seed)
    recognizers: tuple
    keep_curves: bool = False  #: also return the posterior curves of the first trials


@dataclass(frozen=True)
class TuningJob:
    """The temperature objective of ``recognizers`` on one world's tuning trials under one condition."""

    setup: WorldSetup
    condition: Condition
    condition_index: int
    recognizers: tuple


class ConditionResult(NamedTuple):
    world_key: str
    condition: str
    summaries: dict  #: recogniser -> :func:`gr_drl_ros.core.metrics.summarise` of its traces
    curves: dict  #: trial index -> recogniser -> {"t", "p"}, plus "_truth"; empty unless kept


@dataclass
class TrialPosteriors:
    """What each recogniser says over one trial under one condition."""

    delivered: np.ndarray  #: (T,) the delivery mask of the condition's filter
    posteriors: dict = field(default_factory=dict)  #: recogniser -> (times (K,), posteriors (K, G))
    running: dict = field(default_factory=dict)  #: GR_DRL measure -> (T, G) running scores
    #: cost or reference recogniser -> (K, G) its scores of the delivered poses (a cost
    #: recogniser's cost differences, a reference's distances or heading errors)
    pose_scores: dict = field(default_factory=dict)
    #: GR_DRL recogniser with the own-actor check -> its parts over the trial (P_own (T,),
    #: P(g | own actor) (T, G)), mixed into the posterior at any temperature
    own: dict = field(default_factory=dict)


# ---- the worker's cache ------------------------------------------------------------------

_CACHE: dict = {}


def clear_worker_cache() -> None:
    """Forget what this process cached (the sweep calls it when it runs jobs in-process)."""
    _CACHE.clear()


def _trajectories(setup: WorldSetup):
    from gr_drl_ros.evaluation.trajectories import TrajectorySet

    key = ("trajectories", setup.trajectories)
    if key not in _CACHE:
        _CACHE[key] = TrajectorySet.load(Path(setup.trajectories))
    return _CACHE[key]


def _cost_recognizer(setup: WorldSetup, config: CostConfig):
    """The cost recogniser of a world, goal set and configuration; its temperature is given
    at each use, so configurations that differ only in it share the distance fields."""
    from gr_drl_ros.core.baselines import CostRecognizer
    from sim_bridge.world_config import load_world

    settings = tuple((k, v) for k, v in asdict(config).items() if k != "temperature")
    key = ("cost", setup.world_source, setup.goals, settings)
    if key not in _CACHE:
        _CACHE[key] = CostRecognizer(load_world(setup.world_source), np.asarray(setup.goals), config)
    return _CACHE[key]


class PoseScorer(NamedTuple):
    """A recogniser of the delivered poses alone, as the jobs use it: the scores of a sequence
    of poses, and the posteriors of those scores at a temperature."""

    scores: Callable  #: (K, 3) poses -> (K, G) scores
    posterior: Callable  #: ((K, G) scores, temperature) -> (K, G) posteriors


def _pose_scorer(setup: WorldSetup, name: str) -> PoseScorer:
    """The cost or reference recogniser ``name`` of a world's setup, cached."""
    config = setup.configs[name]
    if name in COST_PLANNERS:
        recognizer = _cost_recognizer(setup, config)
        return PoseScorer(recognizer.cost_differences, recognizer.posterior_from_deltas)
    key = ("reference", name, setup.goals)
    if key not in _CACHE:
        _CACHE[key] = REFERENCE_RECOGNIZERS[name](np.asarray(setup.goals))
    recognizer = _CACHE[key]
    return PoseScorer(recognizer.costs, recognizer.posterior_from_costs)


def _clean_scores(setup: WorldSetup) -> dict:
    """(trial, measure) -> per-step scores of the clean observations (the same for every
    noise-free condition: the filters only choose which steps are delivered)."""
    return _CACHE.setdefault(("scores", setup.trajectories), {})


# ---- one trial -------------------------------------------------------------------------------


def filtered_trial(trial: dict, condition: Condition, condition_index: int) -> tuple[np.ndarray, dict]:
    """One trial (a :meth:`TrajectorySet.trial` dict) as the condition delivers it, its filter
    seeded by the trial's seed and the condition's place (:func:`filter_seed`): what every
    recogniser of the sweep, and ``measures_study --conditions``, sees.

    Returns:
        (delivered mask (T,), dict of the observed ``poses``, ``ranges``, ``prev_cmds``, ``cmds``).
    """
    from gr_drl_ros.core.filters import filter_arrays

    filter_cfg = condition.filter_config(filter_seed(trial["seed"], condition_index))
    return filter_arrays(trial["pose"], trial["ranges"], trial["prev_cmd"], trial["cmd"], filter_cfg,
                         exact=condition.mode == "failure")


def trial_posteriors(setup: WorldSetup, trial: int, condition: Condition, condition_index: int,
                     recognizers: tuple, scores_cache: Optional[dict] = None) -> TrialPosteriors:
    """Filter trial ``trial`` of the setup's trajectories by the condition and run every recogniser
    on what is delivered (the GR_DRL measures through the offline batched path of
    :mod:`gr_drl_ros.core.recognizer`, identical to the online ``update()``).

    Args:
        scores_cache: reuse clean scores across noise-free conditions (see :func:`_clean_scores`).
    """
    from gr_drl_ros.core.recognizer import checked_posteriors, score_batch_with
    from gr_drl_ros.evaluation.drivers import load_cached_policy

    trajectories = _trajectories(setup)
    tr = trajectories.trial(trial)
    delivered, noisy = filtered_trial(tr, condition, condition_index)
    out = TrialPosteriors(delivered)
    times = tr["t"][delivered]
    configs = setup.configs
    for name in recognizers:
        if name in POSE_RECOGNIZERS:
            scorer = _pose_scorer(setup, name)
            scores = scorer.scores(noisy["poses"][delivered])
            out.pose_scores[name] = scores
            out.posteriors[name] = (times, scorer.posterior(scores, configs[name].temperature))
            continue
        config = configs[name]
        reuse = condition.noise == "none" and scores_cache is not None
        if reuse and (trial, name) in scores_cache:
            scores = scores_cache[(trial, name)]
        else:
            scores = score_batch_with(load_cached_policy(setup.model), noisy["ranges"], noisy["poses"],
                                      noisy["prev_cmds"], noisy["cmds"], trajectories.goals, config)
            if reuse:
                scores_cache[(trial, name)] = scores
        running, posteriors, own = checked_posteriors(load_cached_policy(setup.model), scores, noisy["ranges"],
                                                      noisy["poses"], noisy["prev_cmds"], noisy["cmds"],
                                                      trajectories.goals, config, delivered)
        if own is not None:
            out.own[name] = own
        out.running[name] = running
        out.posteriors[name] = (times, posteriors[delivered])
    return out


# ---- the jobs ------------------------------------------------------------------------------


def run_condition_job(job: ConditionJob) -> ConditionResult:
    """Metrics of every recogniser of the job over all trials of its world."""
    from gr_drl_ros.core.metrics import Trace, summarise

    trajectories = _trajectories(job.setup)
    scores_cache = _clean_scores(job.setup)
    traces: dict = {r: [] for r in job.recognizers}
    curves: dict = {}
    for i in range(len(trajectories)):
        res = trial_posteriors(job.setup, i, job.condition, job.condition_index, job.recognizers, scores_cache)
        for r in job.recognizers:
            times, posteriors = res.posteriors[r]
            traces[r].append(Trace(times, posteriors, int(trajectories.true_goal[i]), trajectories.duration(i)))
        if job.keep_curves and i < CURVE_TRIALS:
            curves[i] = {r: {"t": res.posteriors[r][0].tolist(), "p": np.round(res.posteriors[r][1], 5).tolist()}
                         for r in job.recognizers}
            curves[i]["_truth"] = {"goal": int(trajectories.true_goal[i]), "event": trajectories.trial(i)["event"]}
    summaries = {r: summarise(traces[r]) for r in job.recognizers}
    return ConditionResult(job.setup.world_key, job.condition.name, summaries, curves)


def run_tuning_job(job: TuningJob) -> dict:
    """The summed online log loss over the temperature grid of each recogniser (a
    :class:`~gr_drl_ros.evaluation.tuning.GridLoss` by name) over the world's tuning trials."""
    from gr_drl_ros.core.recognizer import softmax_posterior

    trajectories = _trajectories(job.setup)
    n_goals = trajectories.goals.shape[0]
    uniform = np.full(n_goals, -math.log(n_goals))
    totals = {r: GridLoss.zeros(len(temperature_grid(r))) for r in job.recognizers}
    for i in range(len(trajectories)):
        res = trial_posteriors(job.setup, i, job.condition, job.condition_index, job.recognizers)
        t_all, duration = trajectories.trial(i)["t"], trajectories.duration(i)
        # the GR_DRL running scores carry over undelivered steps (zero = the prior before any);
        # a cost or reference recogniser's posterior exists only from its first delivered pose on
        at_step = fraction_indices(t_all, duration).clip(0)
        at_delivered = fraction_indices(t_all[res.delivered], duration)
        for r in job.recognizers:
            if r in POSE_RECOGNIZERS:
                posterior_at = _pose_posterior_at(_pose_scorer(job.setup, r).posterior, res.pose_scores[r],
                                                  at_delivered, n_goals)
            else:
                running = res.running[r][at_step]
                own = res.own.get(r)
                own = None if own is None else (own[0][at_step], own[1][at_step])
                posterior_at = lambda T, running=running, own=own: _mixed(softmax_posterior(running, T, uniform), own)  # noqa: E731
            totals[r] = totals[r] + grid_losses(temperature_grid(r), posterior_at, int(trajectories.true_goal[i]))
    return totals


def _mixed(posterior: np.ndarray, own: Optional[tuple]) -> np.ndarray:
    """A GR_DRL posterior with the own-actor check's parts mixed in (None: the check is off)."""
    from gr_drl_ros.core import own_actor

    return posterior if own is None else own_actor.mix(posterior, *own)


def _pose_posterior_at(posterior: Callable, scores: np.ndarray, at_delivered: np.ndarray, n_goals: int):
    """``T -> posteriors`` of a cost or reference recogniser at the fit points (uniform before
    any delivery), from its scores of the delivered poses and its ``posterior(scores, T)``."""
    seen = at_delivered >= 0

    def posterior_at(temperature: float) -> np.ndarray:
        p = np.full((len(at_delivered), n_goals), 1.0 / n_goals)
        if seen.any():
            p[seen] = posterior(scores[at_delivered[seen]], temperature)
        return p

    return posterior_at
