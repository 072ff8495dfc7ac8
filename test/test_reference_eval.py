"""The reference recognisers ``nearest`` and ``heading`` in the evaluator's jobs
(gr_drl_ros.evaluation.jobs): on a hand-made straight drive their metrics are what the geometry
says, they see the same delivered poses as the cost baseline, and their temperatures are fitted
on their own grids. Non-ROS, no policy, no simulator."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gr_drl_ros.core.baselines import CostConfig
from gr_drl_ros.core.reference import ReferenceConfig
from gr_drl_ros.evaluation.conditions import condition_from_name
from gr_drl_ros.evaluation.jobs import (RECOGNIZERS, REFERENCES, ConditionJob, TuningJob, WorldSetup,
                                        clear_worker_cache, run_condition_job, run_tuning_job, trial_posteriors)
from gr_drl_ros.evaluation.trajectories import TrajectorySet
from gr_drl_ros.evaluation.tuning import temperature_grid
from sim_bridge.world_config import load_world

#: the drive starts here and runs along +x, in free space of test_map (whose grid the cost
#: baseline plans on)
ORIGIN = np.array([-4.0, -4.2])
#: A 6 m straight ahead of the start; B nearer the start, off to the left. Along the drive, B is
#: nearer than A while x < 3.275 m from the start ((6 - x)^2 = (x - 1)^2 + 1.5^2)
GOALS = tuple(map(tuple, ORIGIN + [[6.0, 0.0], [1.0, 1.5]]))
CROSSOVER_X = 3.275
DT, STEPS = 0.1, 60  # 1 m/s along +x: x = t


@pytest.fixture(autouse=True)
def _fresh_cache():
    clear_worker_cache()
    yield
    clear_worker_cache()


def _straight_drive(path, yaw: float = 0.0) -> str:
    """One trial from ORIGIN along +x at 1 m/s facing ``yaw``, true goal A, saved like the sweep's."""
    t = np.arange(STEPS) * DT
    pose = np.column_stack([ORIGIN[0] + t, np.full(STEPS, ORIGIN[1]), np.full(STEPS, yaw)])
    cmd = np.tile([1.0, 0.0], (STEPS, 1))
    ts = TrajectorySet(world="hand_made", goal_names=["A", "B"], goals=np.asarray(GOALS), dt=DT,
                       seeds=np.array([7]), true_goal=np.array([0]), event=np.array([1]),
                       offsets=np.array([0, STEPS]), t=t, pose=pose, ranges=np.full((STEPS, 8), 3.0, np.float32),
                       prev_cmd=np.vstack([[0.0, 0.0], cmd[:-1]]), cmd=cmd, moving=np.full((STEPS, 0, 2), np.nan),
                       meta={})
    ts.save(path)
    return str(path)


def _setup(trajectories: str, temperature: float = 0.5, with_cost: bool = False) -> WorldSetup:
    costs = (("cost", CostConfig(temperature=1.0, planner="dijkstra8")),) if with_cost else ()
    return WorldSetup("hand_made", trajectories, load_world("test_map").source, "unused.pt", GOALS, (), costs,
                      tuple((r, ReferenceConfig(temperature=temperature)) for r in REFERENCES))


def test_the_references_are_recognisers_of_the_sweep():
    assert REFERENCES == ("nearest", "heading") and set(REFERENCES) <= set(RECOGNIZERS)
    setup = _setup("unused.npz")
    assert setup.describe("nearest") == {"kind": "reference", "temperature": 0.5}


def test_on_a_straight_drive_facing_the_goal_the_metrics_are_the_geometry(tmp_path):
    setup = _setup(_straight_drive(tmp_path / "straight.npz"))
    res = run_condition_job(ConditionJob(setup, condition_from_name("sampling-100"), 0, REFERENCES))
    heading, nearest = res.summaries["heading"], res.summaries["nearest"]
    # heading: A dead ahead from the first pose on, B always off to the side
    assert heading["top1"] == 1.0 and heading["online_accuracy"] == 1.0
    assert heading["convergence_fraction"]["mean"] == 0.0
    assert heading["recognition_time_s"]["mean"] == pytest.approx(2 * DT)  # the third update in a row
    # nearest: wrong until the robot passes x = 3.275 m, right from x = 3.3 m (t = 3.3 s) on
    assert nearest["top1"] == 1.0 and nearest["recognised_rate"] == 1.0
    assert nearest["convergence_fraction"]["mean"] == pytest.approx(3.3 / (STEPS * DT))
    assert nearest["recognition_time_s"]["mean"] == pytest.approx(3.5)
    # seen at 10 %, ..., 100 % of the 6 s drive (x = 0.6, ..., 6.0): right at x > 3.275 only
    expect = [float(0.6 * k > CROSSOVER_X) for k in range(1, 11)]
    assert nearest["accuracy_vs_fraction"] == expect and nearest["online_accuracy"] == pytest.approx(0.5)
    assert nearest["accuracy_at"]["0.5"] == 0.0 and heading["accuracy_at"]["0.5"] == 1.0
    # the posterior is the Boltzmann one of the distance at the set temperature (0.5 m)
    times, p = trial_posteriors(setup, 0, condition_from_name("sampling-100"), 0, ("nearest",)).posteriors["nearest"]
    d = np.hypot(*(np.asarray(GOALS) - ORIGIN).T)
    np.testing.assert_allclose(p[0], np.exp(-d / 0.5) / np.exp(-d / 0.5).sum())
    assert math.isfinite(nearest["log_loss_online"]) and nearest["log_loss_online"] > heading["log_loss_online"]


def test_facing_the_other_goal_heading_is_wrong_until_that_goal_falls_behind(tmp_path):
    # the same drive with the robot facing B from the start (crabbing along +x): A is `yaw` off
    # the heading throughout, B is dead ahead at first and falls behind as the robot passes it;
    # heading turns to A where B's bearing is 2 yaw, at x = 1 - 1.5 / tan(2 yaw) = 1.625 m
    yaw = math.atan2(1.5, 1.0)
    crossover = 1.0 - 1.5 / math.tan(2 * yaw)
    assert crossover == pytest.approx(1.625)
    setup = _setup(_straight_drive(tmp_path / "crab.npz", yaw=yaw))
    res = run_condition_job(ConditionJob(setup, condition_from_name("sampling-100"), 0, REFERENCES))
    heading = res.summaries["heading"]
    assert heading["accuracy_vs_fraction"] == [float(0.6 * k > crossover) for k in range(1, 11)]
    assert heading["convergence_fraction"]["mean"] == pytest.approx(1.7 / (STEPS * DT))
    assert res.summaries["nearest"] == run_condition_job(
        ConditionJob(_setup(_straight_drive(tmp_path / "straight.npz")), condition_from_name("sampling-100"), 0,
                     REFERENCES)).summaries["nearest"]  # position alone: the heading changes nothing


@pytest.mark.parametrize("condition", ["sampling-30", "failure-50", "gaussian-10db-50"])
def test_the_references_see_the_cost_baselines_delivered_poses(tmp_path, condition):
    setup = _setup(_straight_drive(tmp_path / "straight.npz"), with_cost=True)
    cond = condition_from_name(condition)
    res = trial_posteriors(setup, 0, cond, 3, ("cost", *REFERENCES))
    cost_times = res.posteriors["cost"][0]
    assert 0 < cost_times.size < STEPS  # the filter delivered some steps, not all
    for r in REFERENCES:
        np.testing.assert_array_equal(res.posteriors[r][0], cost_times)
        assert res.pose_scores[r].shape == (cost_times.size, len(GOALS))
    clean = trial_posteriors(setup, 0, condition_from_name("sampling-100"), 3, REFERENCES)
    if cond.noise != "none":  # noisy poses: the scores differ from the clean ones at the same steps
        k = np.flatnonzero(res.delivered)
        assert not np.allclose(res.pose_scores["heading"], clean.pose_scores["heading"][k])
    else:
        np.testing.assert_allclose(res.pose_scores["nearest"], clean.pose_scores["nearest"][res.delivered])


def test_the_tuning_objective_covers_each_references_own_grid(tmp_path):
    setup = _setup(_straight_drive(tmp_path / "straight.npz"))
    totals = run_tuning_job(TuningJob(setup, condition_from_name("sampling-100"), 1000, REFERENCES))
    for r in REFERENCES:
        grid = temperature_grid(r)
        assert grid is not temperature_grid("no such recogniser")  # a grid of its own, not the wide one
        assert totals[r].n == 10 and totals[r].log_loss_sum.shape == grid.shape
    # heading is right everywhere: the colder the surer, so the loss falls across the grid;
    # nearest is wrong on half the points: a very cold posterior is punished there
    heading, nearest = totals["heading"].mean_log_loss(), totals["nearest"].mean_log_loss()
    assert np.all(np.diff(heading) >= -1e-12) and heading[0] < 1e-3
    assert int(np.argmin(nearest)) not in (0, len(nearest) - 1)


def test_the_measures_study_scores_the_references_as_the_sweep_does(tmp_path):
    """measures_study (the pooled fit over tuning agents) has the two floors as candidates; its
    posterior of them is the recogniser's own, so on the same drive its metrics are the jobs'."""
    from gr_drl_ros.evaluation import measures_study as ms

    path = _straight_drive(tmp_path / "straight.npz")
    ts = TrajectorySet.load(tmp_path / "straight.npz")
    assert set(REFERENCES) <= set(ms.CANDIDATES)
    jobs = run_condition_job(ConditionJob(_setup(path, temperature=0.5), condition_from_name("sampling-100"), 0,
                                          REFERENCES)).summaries
    for r in REFERENCES:
        study = ms.summary(ms.reference_parts(ts, r), 0.5, 1.0, False)
        for key in ("online_accuracy", "accuracy_vs_fraction", "recognition_time_s", "top1"):
            assert study[key] == pytest.approx(jobs[r][key]), (r, key)
        assert study["log_loss_online"] == pytest.approx(jobs[r]["log_loss_online"])
    # the study's pooled fit runs over them (no policy needed): one temperature each
    results = ms.study(None, {"static": [(None, ts)], "dynamic": []}, {"straight": (None, ts)}, REFERENCES)
    for r in REFERENCES:
        assert results[r]["fit"]["temperature"] in ms.TEMPERATURES
        assert results[r]["cells"]["straight"]["online_accuracy"] == jobs[r]["online_accuracy"]


@pytest.mark.parametrize("condition", ["gaussian-10db-50", "failure-50"])
def test_under_a_condition_the_measures_study_sees_what_the_sweep_delivers(tmp_path, condition):
    """measures_study --conditions: the study's trials go through the sweep's filter with the
    sweep's seeds, so its metrics of the floors are the jobs' under the same condition, and not
    the clean ones; the fit pools the tuning loss over the conditions and reports each."""
    from gr_drl_ros.evaluation import measures_study as ms
    from gr_drl_ros.evaluation.conditions import standard_conditions

    path = _straight_drive(tmp_path / "straight.npz")
    ts = TrajectorySet.load(path)
    cond, clean = condition_from_name(condition), condition_from_name("sampling-100")
    index = ms.condition_indices([cond])[0]
    assert index == [c.name for c in standard_conditions()].index(condition)
    jobs = run_condition_job(ConditionJob(_setup(path, temperature=0.5), cond, index, REFERENCES)).summaries
    for r in REFERENCES:
        noisy = ms.summary(ms.reference_parts(ts, r, ms.Observed(ts, cond, index)), 0.5, 1.0, False)
        for key in ("online_accuracy", "accuracy_vs_fraction", "recognition_time_s", "top1", "log_loss_online"):
            assert noisy[key] == pytest.approx(jobs[r][key]), (r, key)
    as_recorded = ms.summary(ms.reference_parts(ts, "heading"), 0.5, 1.0, False)
    assert as_recorded["log_loss_online"] != pytest.approx(jobs["heading"]["log_loss_online"])
    results = ms.study(None, {"static": [(None, ts)], "dynamic": []}, {"straight": (None, ts)}, REFERENCES,
                       conditions=[clean, cond])
    for r in REFERENCES:
        fit, cells = results[r]["fit"], results[r]["cells"]
        assert set(cells) == {"sampling-100/straight", f"{condition}/straight"}
        assert cells[f"{condition}/straight"]["online_accuracy"] == jobs[r]["online_accuracy"]
        by_condition = fit["tune_log_loss_by_condition"]
        assert set(by_condition) == {"sampling-100", condition}
        assert fit["tune_log_loss"] == pytest.approx(np.mean(list(by_condition.values())))
