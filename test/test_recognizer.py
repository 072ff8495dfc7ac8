"""The recogniser core: batched scoring equals a per-goal loop and the critic itself, the
incremental update equals scoring the prefix, the offline path equals the online one,
posteriors are finite and sum to 1, resets, bad input, and (with the shipped model) each
measure ranks first the goal an actor trajectory drives to. No ROS."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
import torch

from gr_drl_ros import paths
from gr_drl_ros.core.filters import FilterConfig, delivery_mask
from gr_drl_ros.training.nav_env import NavEnv
from gr_drl_ros.core.recognizer import (MEASURES, Observation, Recognizer, RecognizerConfig, distance_term,
                                        floor_scores, goal_distances, observations_to_arrays,
                                        posteriors_from_scores, score_batch)
from gr_drl_ros.core.scan_denoise import ScanDenoise
from gr_drl_ros.core.state import StateSpec, build_states, cmd_to_action, laser_sectors
from gr_drl_ros.core.td3 import TD3, TD3Config, load_policy
from sim_bridge.world_config import load_world, parse_world

#: the measures :func:`reference_scores` defines goal by goal (the others: test_measures.py)
REFERENCE_MEASURES = ("maxutil", "advantage", "likelihood")
GOALS = np.array([[3.6, 3.8], [4.0, 1.4], [4.0, -1.4], [3.6, -3.8], [0.4, 4.2]])


@pytest.fixture(scope="module")
def policy(tmp_path_factory):
    """A randomly initialised but real checkpoint, saved and loaded like any model."""
    path = tmp_path_factory.mktemp("model") / "random.pt"
    TD3(StateSpec(), TD3Config(hidden1=64, hidden2=48), seed=3).save(path)
    return load_policy(path)


def random_stream(T: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    ranges = rng.uniform(0.3, 7.0, (T, 180))
    ranges[:, ::11] = np.inf
    poses = np.c_[rng.uniform(-4, 2, (T, 2)), rng.uniform(-3, 3, T)]
    cmds = np.c_[rng.uniform(0, 0.5, T), rng.uniform(-1, 1, T)]
    prev = np.r_[[[0.0, 0.0]], cmds[:-1]]
    return [Observation(0.1 * t, tuple(poses[t]), ranges[t], tuple(prev[t]), tuple(cmds[t])) for t in range(T)]


def reference_scores(policy, obs: Observation, goals, measure, sigma=0.3, head="min", denoise=ScanDenoise()):
    """The measure computed goal by goal with the td3 modules directly (the definition)."""
    spec = policy.spec
    out = []
    for g in goals:
        s = torch.as_tensor(build_states(laser_sectors(denoise.apply(obs.ranges), spec), np.array(obs.pose),
                                         np.array(obs.prev_cmd), np.array([g]), spec))
        a = torch.as_tensor(cmd_to_action(np.array(obs.cmd), spec))[None]
        q = (lambda s_, a_: policy.critic.q_min(s_, a_)) if head == "min" else \
            (lambda s_, a_: policy.critic(s_, a_)[0][:, 0])
        with torch.no_grad():
            mu = policy.actor(s)
            if measure == "maxutil":
                v = q(s, a)
            elif measure == "advantage":
                v = q(s, a) - q(s, mu)
            else:
                v = -((a - mu) ** 2).sum(-1) / (2 * sigma ** 2)
        out.append(float(v[0]))
    return np.array(out)


@pytest.mark.parametrize("measure", REFERENCE_MEASURES)
@pytest.mark.parametrize("head", ["min", "q1"])
def test_batched_equals_per_goal_loop(policy, measure, head):
    obs = random_stream(3, seed=1)[2]
    rec = Recognizer(policy, GOALS, RecognizerConfig(measure=measure, critic_head=head, sigma=0.4, advantage_weight=0.0))
    got = rec.step_scores(obs)
    ref = reference_scores(policy, obs, GOALS, measure, sigma=0.4, head=head)
    np.testing.assert_allclose(got, ref, rtol=1e-5, atol=1e-5)
    assert got.shape == (5,)
    if measure == "maxutil":  # the default's advantage term: Q1's advantage, goal by goal, weighted
        with_adv = Recognizer(policy, GOALS, RecognizerConfig(measure=measure, critic_head=head, advantage_weight=0.7))
        np.testing.assert_allclose(with_adv.step_scores(obs),
                                   ref + 0.7 * reference_scores(policy, obs, GOALS, "advantage", head="q1"),
                                   rtol=1e-5, atol=1e-4)
    # the offline path for one step gives the same
    arr = observations_to_arrays([obs])
    off = score_batch(policy, arr["ranges"], arr["poses"], arr["prev_cmds"], arr["cmds"], GOALS, measure,
                      sigma=0.4, critic_head=head)
    np.testing.assert_allclose(off[0], ref, rtol=1e-5, atol=1e-5)


@pytest.mark.parametrize("measure", MEASURES)
def test_incremental_equals_scoring_the_whole_prefix(policy, measure):
    stream = random_stream(40, seed=2)
    rec = Recognizer(policy, GOALS, RecognizerConfig(measure=measure))
    for k, obs in enumerate(stream, 1):
        rec.update(obs)
        if k in (1, 7, 40):
            arr = observations_to_arrays(stream[:k])
            steps = score_batch(policy, arr["ranges"], arr["poses"], arr["prev_cmds"], arr["cmds"], GOALS,
                                measure, advantage_weight=RecognizerConfig(measure=measure).advantage)
            prefix = posteriors_from_scores(steps, RecognizerConfig(measure=measure), cmds=arr["cmds"],
                                            distances=goal_distances(arr["poses"], GOALS))[0][-1]
            np.testing.assert_allclose(rec.scores, prefix, rtol=1e-5, atol=1e-4)
    assert rec.n_updates == 40 and rec.last_time == pytest.approx(3.9)


@pytest.mark.parametrize("measure", MEASURES)
@pytest.mark.parametrize("forgetting, floor", [(0.0, 0.0), (0.2, 0.0), (0.0, 3.0)])
@pytest.mark.parametrize("mode", ["sampling", "failure"])
def test_offline_posteriors_equal_online_updates(policy, measure, forgetting, floor, mode):
    stream = random_stream(60, seed=3)
    # the running sums alone: the own-actor check's equality is test_own_actor's
    cfg = RecognizerConfig(measure=measure, forgetting=forgetting, temperature=2.0, prior=(1, 2, 3, 4, 5),
                           score_floor=floor, own_actor_prior=0.0)
    mask = delivery_mask(len(stream), FilterConfig(observability=0.4, mode=mode, outage_steps=5, seed=1))
    arr = observations_to_arrays(stream)
    # the pre-pooled path takes sectors as they are: pool the scans the way the recogniser does
    steps = score_batch(policy, laser_sectors(cfg.denoise.apply(arr["ranges"]), policy.spec), arr["poses"], arr["prev_cmds"],
                        arr["cmds"], GOALS, measure, advantage_weight=cfg.advantage)
    dist = goal_distances(arr["poses"], GOALS)
    running, post = posteriors_from_scores(steps, cfg, mask, arr["cmds"], dist)
    rec = Recognizer(policy, GOALS, cfg)
    prior = np.arange(1, 6) / 15.0
    np.testing.assert_allclose(rec.posterior, prior, atol=1e-12)
    for t, obs in enumerate(stream):
        if mask[t]:
            rec.update(obs)
        np.testing.assert_allclose(rec.scores, running[t], rtol=1e-5, atol=1e-4)
        np.testing.assert_allclose(rec.posterior, post[t], rtol=1e-4, atol=1e-6)
    assert rec.n_updates == int(mask.sum())


def pausing_stream(T: int, seed: int):
    """A random stream with a pause (steps 10-17: v = omega = 0, or a creep below 0.01), a turn
    in place (step 25: v = 0, omega = 0.8) and a stop at the end (the last 5 steps)."""
    stream = random_stream(T, seed=seed)
    cmds = [o.cmd for o in stream]
    for t in range(10, 18):
        cmds[t] = (0.0, 0.0) if t % 2 else (0.004, -0.006)
    cmds[25] = (0.0, 0.8)
    for t in range(T - 5, T):
        cmds[t] = (0.0, 0.0)
    return [replace(o, prev_cmd=cmds[t - 1] if t else (0.0, 0.0), cmd=cmds[t]) for t, o in enumerate(stream)]


@pytest.mark.parametrize("measure", ["maxutil", "likelihood+progress_facing"])
@pytest.mark.parametrize("mode", ["sampling", "failure"])
def test_offline_hold_equals_online_hold(policy, measure, mode):
    stream = pausing_stream(50, seed=9)
    cfg = RecognizerConfig(measure=measure, forgetting=0.3, temperature=2.0, hold_below=0.01, own_actor_prior=0.0)
    mask = delivery_mask(len(stream), FilterConfig(observability=0.7, mode=mode, outage_steps=3, seed=2))
    arr = observations_to_arrays(stream)
    steps = score_batch(policy, laser_sectors(cfg.denoise.apply(arr["ranges"]), policy.spec), arr["poses"],
                        arr["prev_cmds"], arr["cmds"], GOALS, measure, advantage_weight=cfg.advantage)
    dist = goal_distances(arr["poses"], GOALS)
    running, post = posteriors_from_scores(steps, cfg, mask, arr["cmds"], dist)
    rec = Recognizer(policy, GOALS, cfg)
    for t, obs in enumerate(stream):
        if mask[t]:
            rec.update(obs)
        np.testing.assert_allclose(rec.scores, running[t], rtol=1e-5, atol=1e-4)
        np.testing.assert_allclose(rec.posterior, post[t], rtol=1e-4, atol=1e-6)
    assert rec.n_updates == int(mask.sum())  # held observations are taken, only not scored
    # without hold the pause changes the scores
    assert not np.allclose(posteriors_from_scores(steps, replace(cfg, hold_below=0.0), mask, distances=dist)[0],
                           running)


def test_held_steps_leave_scores_and_posterior_unchanged(policy):
    # offline, a known answer: forgetting 0.5, step 2 held, step 3 (turning in place) is not
    x = np.array([[1.0, 0.0], [2.0, 0.0], [5.0, 5.0], [3.0, 0.0]])
    cmds = np.array([[0.2, 0.1], [0.3, 0.0], [0.005, -0.005], [0.0, 0.4]])
    cfg = RecognizerConfig(forgetting=0.5, temperature=1.0, hold_below=0.01, distance_weight=0.0)
    running, post = posteriors_from_scores(x, cfg, cmds=cmds)
    np.testing.assert_allclose(running[:, 0], [1.0, 2.5, 2.5, 4.25])
    np.testing.assert_allclose(running[:, 1], 0.0)
    np.testing.assert_array_equal(post[2], post[1])
    np.testing.assert_allclose(posteriors_from_scores(x, replace(cfg, hold_below=0.0))[0][:, 0],
                               [1.0, 2.5, 6.25, 6.125])
    with pytest.raises(ValueError, match="needs the observed commands"):
        posteriors_from_scores(x, cfg)
    with pytest.raises(ValueError, match="commands for 3 steps"):
        posteriors_from_scores(x, cfg, cmds=cmds[:3])
    # online: a stop is held, a turn in place is not, and hold_below = 0 holds nothing (the
    # stream's poses jump during the pause: without the distance term, which follows the pose)
    stream = pausing_stream(40, seed=10)
    rec = Recognizer(policy, GOALS, RecognizerConfig(forgetting=0.3, hold_below=0.01, distance_weight=0.0))
    off = Recognizer(policy, GOALS, RecognizerConfig(forgetting=0.3, hold_below=0.0, distance_weight=0.0))
    for t, obs in enumerate(stream):
        before, p_before = rec.scores, rec.posterior
        p = rec.update(obs)
        off.update(obs)
        if 10 <= t < 18 or t >= 35:
            np.testing.assert_array_equal(rec.scores, before)
            np.testing.assert_array_equal(p, p_before)
            np.testing.assert_array_equal(rec.last_step_scores, 0.0)
            assert not np.allclose(off.last_step_scores, 0.0)
        else:
            assert not np.array_equal(rec.scores, before), t
    assert rec.n_updates == 40 and rec.last_time == pytest.approx(3.9)


def test_distance_term_known_answer_offline_and_online(policy):
    # offline: no scores, two goals; the term is the distance at the last delivered step
    goals = np.array([[0.0, 0.0], [3.0, 4.0]])
    poses = np.array([[0.0, 0.0, 0.0], [3.0, 0.0, 0.0], [3.0, 4.0, 0.0]])
    cfg = RecognizerConfig(temperature=1.0, distance_weight=0.5, hold_below=0.0)
    dist = goal_distances(poses, goals)
    np.testing.assert_allclose(dist, [[0.0, 5.0], [3.0, 4.0], [5.0, 0.0]])
    running, post = posteriors_from_scores(np.zeros((3, 2)), cfg, np.array([False, True, False]), distances=dist)
    np.testing.assert_array_equal(running, 0.0)  # the sums; the term is the posterior's
    np.testing.assert_allclose(distance_term(dist, cfg, 3, 2, np.array([False, True, False])),
                               [[0.0, 0.0], [1.5, 2.0], [1.5, 2.0]])
    np.testing.assert_allclose(post[1], [1 / (1 + np.exp(-0.5)), 1 / (1 + np.exp(0.5))])
    np.testing.assert_allclose(post[2], post[1])
    np.testing.assert_allclose(post[0], [0.5, 0.5])
    with pytest.raises(ValueError, match="needs the observed poses' goal distances"):
        posteriors_from_scores(np.zeros((3, 2)), cfg)
    with pytest.raises(ValueError, match=r"goal distances have shape \(2, 2\), expected \(3, 2\)"):
        posteriors_from_scores(np.zeros((3, 2)), cfg, distances=dist[:2])
    for bad in (-1.0, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="distance_weight"):
            RecognizerConfig(distance_weight=bad)
    # online: the same running sums, and the posterior their softmax less the weight times the
    # last observation's distances (a held one's too)
    stream = pausing_stream(30, seed=11)
    with_d = Recognizer(policy, GOALS, RecognizerConfig(distance_weight=10.0, own_actor_prior=0.0))
    without = Recognizer(policy, GOALS, RecognizerConfig(distance_weight=0.0, own_actor_prior=0.0))
    np.testing.assert_array_equal(with_d.scores, 0.0)
    for obs in stream:
        p = with_d.update(obs)
        without.update(obs)
        d = np.hypot(*(GOALS - np.asarray(obs.pose[:2])).T)
        np.testing.assert_array_equal(with_d.scores, without.scores)
        z = (without.scores - 10.0 * d) / with_d.cfg.temperature
        np.testing.assert_allclose(p, np.exp(z - z.max()) / np.exp(z - z.max()).sum(), rtol=1e-9)
    with_d.configure(replace(with_d.cfg, distance_weight=0.0))  # a posterior setting: the sums stay
    np.testing.assert_allclose(with_d.posterior, without.posterior)


def test_posteriors_finite_and_normalised_even_for_extreme_scores(policy):
    for measure in MEASURES:
        rec = Recognizer(policy, GOALS, RecognizerConfig(measure=measure, temperature=1e-6))
        for obs in random_stream(30, seed=4):
            p = rec.update(obs)
            assert np.all(np.isfinite(p)) and abs(p.sum() - 1.0) < 1e-12 and np.all(p >= 0)
    x = np.array([[1e300, -1e300, 0.0], [np.float64(1e308), 1e308, -1e308]])
    _, post = posteriors_from_scores(x, RecognizerConfig(measure="likelihood", temperature=1e-3, hold_below=0.0,
                                                         distance_weight=0.0))
    assert np.all(np.isfinite(post)) and np.allclose(post.sum(1), 1.0)


def test_goal_set_change_resets_and_times_are_taken_as_given(policy):
    stream = random_stream(20, seed=5)
    rec = Recognizer(policy, GOALS, RecognizerConfig(reorder_tolerance_s=0.5, forgetting=0.0))
    for obs in stream[:10]:
        rec.update(obs)
    # an older observation is scored like any other: the time rules are the bookkeeper's
    # (test_bookkeeping.py), applied before the recogniser by the node and `evaluate bag`
    step = rec.step_scores(stream[7])
    before = rec.scores
    rec.update(stream[7])
    assert rec.n_updates == 11 and rec.last_time == pytest.approx(stream[7].t)
    np.testing.assert_allclose(rec.scores, before + step, rtol=1e-12)
    # the same goal set is not a change
    assert not rec.set_goals(GOALS.copy(), [f"G{i}" for i in range(1, 6)])
    assert rec.n_updates == 11
    # a new goal set resets
    assert rec.set_goals(GOALS[:3], ["a", "b", "c"])
    assert rec.n_updates == 0 and rec.goal_ids == ["a", "b", "c"] and rec.posterior.shape == (3,)
    np.testing.assert_allclose(rec.posterior, 1 / 3)
    rec.update(stream[0])
    assert rec.n_updates == 1 and rec.last_time == 0.0
    fresh = Recognizer(policy, GOALS[:3], RecognizerConfig())
    fresh.update(stream[0])
    np.testing.assert_allclose(rec.scores, fresh.scores, rtol=1e-6)


@pytest.mark.parametrize("goals, ids, match", [
    (np.zeros((0, 2)), None, "empty"),
    (np.array([[1.0, 2.0, 3.0]]), None, "shape"),
    (np.array([[1.0, np.nan], [2.0, 2.0]]), None, "not finite"),
    (np.array([[1.0, 1.0], [1.0, 1.0]]), None, "same position"),
    (np.array([[1.0, 1.0], [2.0, 2.0]]), ["a", "a"], "duplicates"),
    (np.array([[1.0, 1.0], [2.0, 2.0]]), ["a"], "ids"),
])
def test_bad_goal_sets_raise_and_leave_the_recogniser_as_it_was(policy, goals, ids, match):
    rec = Recognizer(policy, GOALS)
    rec.update(random_stream(1)[0])
    with pytest.raises(ValueError, match=match):
        rec.set_goals(goals, ids)
    assert rec.n_updates == 1 and len(rec.goal_ids) == 5
    with pytest.raises(ValueError, match=match):
        Recognizer(policy, goals, goal_ids=ids)


@pytest.mark.parametrize("change, match", [
    ({"pose": (np.nan, 0.0, 0.0)}, "pose"),
    ({"pose": (0.0, np.inf, 0.0)}, "pose"),
    ({"cmd": (0.1, np.nan)}, "cmd"),
    ({"prev_cmd": (np.inf, 0.0)}, "prev_cmd"),
    ({"ranges": np.ones(90)}, "90 beams"),
    ({"ranges": np.ones(0)}, "0 beams"),
    ({"t": float("nan")}, "time"),
])
def test_bad_observations_raise_and_change_nothing(policy, change, match):
    import dataclasses

    rec = Recognizer(policy, GOALS)
    good = random_stream(2)
    rec.update(good[0])
    before = rec.scores
    with pytest.raises(ValueError, match=match):
        rec.update(dataclasses.replace(good[1], **change))
    assert rec.n_updates == 1 and np.array_equal(rec.scores, before)
    rec.update(good[1])
    assert rec.n_updates == 2


@pytest.mark.parametrize("kw, match", [
    ({"measure": "kl"}, "measure"), ({"temperature": 0.0}, "temperature"), ({"forgetting": 1.0}, "forgetting"),
    ({"sigma": -1.0}, "sigma"), ({"critic_head": "q3"}, "critic_head"), ({"prior": (1.0, -1.0)}, "prior"),
    ({"reorder_tolerance_s": -1.0}, "reorder"), ({"score_floor": -1.0}, "score_floor"),
    ({"score_floor": math.nan}, "score_floor"), ({"hold_below": -0.01}, "hold_below"),
    ({"hold_below": math.inf}, "hold_below"),
])
def test_bad_config_refused(kw, match):
    with pytest.raises(ValueError, match=match):
        RecognizerConfig(**kw)


def test_score_floor_bounds_what_one_observation_costs_a_goal(policy):
    s = np.array([0.0, -1.0, -5.0, -50.0, -1e6])
    np.testing.assert_array_equal(floor_scores(s, 0.0), s)  # off: unchanged
    f = floor_scores(s, 5.0)
    np.testing.assert_allclose(f, np.log(np.exp(s) + np.exp(-5.0)))
    assert np.all(f >= -5.0) and np.all(f > s)
    assert f[0] == pytest.approx(0.0, abs=0.01) and f[3] == pytest.approx(-5.0, abs=1e-9)
    # online: one wildly wrong action moves the running scores by at most ~F apart
    cfg = RecognizerConfig(measure="likelihood", temperature=1.0, score_floor=5.0, sigma=0.01)
    rec = Recognizer(policy, GOALS, cfg)
    obs = random_stream(1, seed=8)[0]
    raw = rec.step_scores(obs)
    rec.update(obs)
    assert raw.min() < -50  # a narrow likelihood makes the raw scores huge
    np.testing.assert_allclose(rec.scores, floor_scores(raw, 5.0))
    np.testing.assert_allclose(rec.last_step_scores, rec.scores)
    assert np.ptp(rec.scores) <= 5.0
    # a new floor restarts the scores (they are sums of floored scores), a new temperature does not
    rec.configure(RecognizerConfig(measure="likelihood", temperature=2.0, score_floor=5.0, sigma=0.01))
    assert rec.n_updates == 1
    rec.configure(RecognizerConfig(measure="likelihood", temperature=2.0, score_floor=2.0, sigma=0.01))
    assert rec.n_updates == 0
    # raw Q (maxutil) is not a log-density: the floor does not apply to it
    assert RecognizerConfig(measure="maxutil", score_floor=5.0).floor == 0.0
    q = Recognizer(policy, GOALS, RecognizerConfig(measure="maxutil", score_floor=5.0))
    q.update(obs)
    np.testing.assert_allclose(q.scores, q.step_scores(obs))


def test_prior_length_must_match_goals(policy):
    with pytest.raises(ValueError, match="prior"):
        Recognizer(policy, GOALS, RecognizerConfig(prior=(1.0, 2.0)))


def test_configure_keeps_or_restarts_scores(policy):
    rec = Recognizer(policy, GOALS, RecognizerConfig(temperature=1.0))
    for obs in random_stream(5):
        rec.update(obs)
    rec.configure(RecognizerConfig(temperature=5.0))
    assert rec.n_updates == 5
    rec.configure(RecognizerConfig(measure="likelihood"))  # another measure: a scoring change
    assert rec.n_updates == 0 and np.all(rec.scores == 0)


# ---- with the shipped model -------------------------------------------------------------------

@pytest.fixture(scope="module")
def shipped():
    return load_policy(paths.default_model())


def actor_trajectory(policy, goal_index: int, seed: int, max_steps: int = 400, world=None, start=None):
    """Drive the actor to a goal of a world (the test map by default) inside the simulated
    world; returns the observer's view of the drive and how it ended."""
    cfg = world or load_world("test_map")
    env = NavEnv(cfg, seed=seed, max_steps=max_steps)
    try:
        state, _ = env.reset(seed=seed, goal=cfg.goals[goal_index], start=start)
        stream, prev, t = [], (0.0, 0.0), 0.0
        while True:
            w = env.world
            pose, ranges = w.pose, env._scan.copy()
            a = policy.act(state[None])[0]
            cmd = tuple(float(c) for c in np.array([policy.spec.v_max * (a[0] + 1) / 2,
                                                    policy.spec.omega_max * a[1]]))
            stream.append(Observation(t, tuple(pose), ranges, prev, cmd))
            state, _, term, trunc, info = env.step(a)
            prev, t = (w.v, w.omega), t + cfg.dt
            if term or trunc:
                return stream, info["event"]
    finally:
        env.close()


def open_arena():
    """A constructed case: an empty arena, the robot at the origin facing +x, four goals all
    4 m away at bearings +-35 and +-100 degrees, so every goal's state starts equally good and
    only where the actions lead tells the goals apart."""
    goals = [{"name": f"B{i}", "x": round(4 * math.cos(math.radians(b)), 3),
              "y": round(4 * math.sin(math.radians(b)), 3)} for i, b in enumerate((35, -35, 100, -100))]
    return parse_world({"name": "open_arena", "arena": {"x": [-6.0, 6.0], "y": [-6.0, 6.0]},
                        "goals": goals, "goal_tolerance": 0.3, "dt": 0.1})


@pytest.fixture(scope="module")
def test_map_drives(shipped):
    """One actor drive to each test-map goal (index, observations, how it ended)."""
    cfg = load_world("test_map")
    return [(gi, *actor_trajectory(shipped, gi, seed=10 + gi)) for gi in range(len(cfg.goals))]


@pytest.mark.parametrize("measure", REFERENCE_MEASURES)
def test_each_measure_ranks_the_goal_the_actor_drives_to_first_in_the_open(shipped, measure):
    world = open_arena()
    goals = np.array([[g.x, g.y] for g in world.goals])
    for gi in range(len(goals)):
        stream, event = actor_trajectory(shipped, gi, seed=gi, world=world, start=(0.0, 0.0, 0.0))
        assert event == "goal", f"the shipped actor did not reach {world.goals[gi].name} ({event})"
        rec = Recognizer(shipped, goals, RecognizerConfig(measure=measure))
        for obs in stream:
            post = rec.update(obs)
        assert int(np.argmax(post)) == gi, (measure, world.goals[gi].name, post.round(3).tolist())


@pytest.mark.parametrize("measure", ["advantage", "likelihood"])
def test_advantage_and_likelihood_rank_the_true_goal_first_on_the_test_map(shipped, test_map_drives, measure):
    """On the test map (obstacles; neighbouring goals share a path prefix). ``maxutil`` is not
    asserted here: raw Q also says how good the state is for each goal, and it picks a
    neighbour on some drives (0.83 of 40 drives right with the shipped model; the
    evaluator's tables report it)."""
    cfg = load_world("test_map")
    goals = np.array([[g.x, g.y] for g in cfg.goals])
    for gi, stream, event in test_map_drives:
        assert event == "goal", f"the shipped actor did not reach {cfg.goals[gi].name} ({event})"
        rec = Recognizer(shipped, goals, RecognizerConfig(measure=measure))
        for obs in stream:
            post = rec.update(obs)
        assert int(np.argmax(post)) == gi, (measure, cfg.goals[gi].name, post.round(3).tolist())


def test_the_previous_command_enters_the_state_within_the_robot_limits():
    """prev_cmd beyond the limits (reverse, an odometry twist over v_max, a corrupt 1e308) is
    clipped as every training state is; a 1e308 twist used to put inf into the networks."""
    from gr_drl_ros.core.state import StateSpec, build_states

    spec = StateSpec()
    prev = np.array([[-0.2, 0.5], [2 * spec.v_max, -3 * spec.omega_max], [1e308, 1e308], [0.25, 0.5]])
    s = build_states(np.ones((4, spec.sectors)), np.zeros((4, 3)), prev, np.array([[1.0, 0.0]]), spec)
    v, w = s[:, 0, -2], s[:, 0, -1]
    np.testing.assert_allclose(v, [0.0, 1.0, 1.0, 0.25 / spec.v_max])
    np.testing.assert_allclose(w, [0.5 / spec.omega_max, -1.0, 1.0, 0.5 / spec.omega_max])
    assert np.all(np.isfinite(s))


@pytest.mark.parametrize("beams", [180, 182, 40])
def test_laser_sectors_count_every_odd_reading_as_the_range(beams):
    """Sectors are the minimum of their beams after each beam is clipped to [0, range_max]
    and a non-finite one (NaN, +inf, -inf) counts as range_max, whichever order the pooling
    takes; rows with -inf and rows of only odd readings included."""
    spec = StateSpec(beams=beams, sectors=20)
    rng = np.random.default_rng(beams)
    odd = np.array([np.nan, np.inf, -np.inf, -1.0, 0.0, 0.3, 2.0, 7.0, 9.0, 1e300])
    r = rng.choice(odd, (400, beams), p=[.02, .05, .02, .01, .01, .3, .3, .1, .1, .09])
    r[0] = np.nan
    r[1] = -np.inf
    r[2, : beams // 20] = np.inf
    want = np.clip(np.where(np.isfinite(r), r, spec.range_max), 0.0, spec.range_max)
    edges = np.linspace(0, beams, 21).round().astype(int)
    want = np.stack([want[:, a:b].min(-1) for a, b in zip(edges[:-1], edges[1:])], -1) / spec.range_max
    got = laser_sectors(r.reshape(20, 20, beams), spec).reshape(400, 20)
    assert np.array_equal(got, want) and got[0].tolist() == [1.0] * 20 and got[1].tolist() == [1.0] * 20
