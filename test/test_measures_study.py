"""measures_study's tuning layouts: every one the study uses builds, passes the world checks and
holds its goals (a draw the world check refuses is drawn again, not a crash)."""

from __future__ import annotations

import pytest

from gr_drl_ros.evaluation.measures_study import tuning_worlds
from sim_bridge.world_config import evaluation_maps


@pytest.mark.parametrize("dynamic", [False, True])
def test_the_default_tuning_layouts_build(dynamic):
    worlds = tuning_worlds(3, dynamic)
    assert len({w.name for w in worlds}) == 3
    for w in worlds:
        assert len(w.goals) == 5 and w.start_region is not None
        assert (w.moving.count == 3) == dynamic
        assert not w.name.startswith(("test_map", "eval_")) and w.name not in evaluation_maps()


def test_the_default_beats_the_cost_baseline_on_planner_drives(tmp_path):
    """A regression guard, not the benchmark: the node's default recogniser (RecognizerConfig(),
    map-free, through the offline path the sweep runs: forgetting, hold, distance term and
    own-actor check) against the fast-marching cost baseline (with the map) on eight seeded
    planner drives in each of two held-out layouts, by online accuracy (which no temperature
    changes). The full comparison is docs/results/matrix (the README's command)."""
    import torch

    from gr_drl_ros import paths
    from gr_drl_ros.core.metrics import Trace, summarise
    from gr_drl_ros.core.recognizer import RecognizerConfig, checked_posteriors, score_batch_with
    from gr_drl_ros.core.td3 import load_policy
    from gr_drl_ros.evaluation import measures_study as ms
    from gr_drl_ros.evaluation.agents import ZooAgent
    from sim_bridge.world_config import load_world

    torch.set_num_threads(1)
    policy, cfg = load_policy(paths.default_model()), RecognizerConfig()
    ours, baseline = [], []
    for name in ("eval_clutter", "eval_rooms"):
        world = load_world(name)
        ts = ms.trajectory_sets(ZooAgent("planner", str(policy.path)), None, [world], 8, 0, tmp_path)[0]
        assert ts.event_counts().get("goal", 0) == 8  # the planner reaches every goal
        traces = []
        for i in range(len(ts)):
            tr = ts.trial(i)
            run = (tr["ranges"], tr["pose"], tr["prev_cmd"], tr["cmd"])
            post = checked_posteriors(policy, score_batch_with(policy, *run, ts.goals, cfg), *run, ts.goals, cfg)[1]
            traces.append(Trace(tr["t"], post, tr["true_goal"], tr["duration"]))
        ours.append(summarise(traces)["online_accuracy"])
        baseline.append(ms.summary(ms.cost_parts(world, ts), 1.0, 1.0, True)["online_accuracy"])
    assert sum(ours) > sum(baseline), (ours, baseline)


def test_a_candidate_names_its_action_grid():
    from gr_drl_ros.evaluation.measures_study import parse_candidate

    assert parse_candidate("boltzmann+progress_facing") == ("boltzmann+progress_facing", 2)  # the default grid
    assert parse_candidate("boltzmann@5") == ("boltzmann", 5)
    for bad in ("boltzmann@1", "boltzmann@x", "likelihood@5", "nosuch", "fmm@3"):
        with pytest.raises(ValueError, match="candidate"):
            parse_candidate(bad)


def test_an_unknown_condition_is_refused_naming_it(capsys):
    from gr_drl_ros.evaluation.measures_study import main

    assert main(["--conditions", "sampling-100,gaussian-10db", "--candidates", "maxutil"]) == 2
    err = capsys.readouterr().err
    assert "--conditions sampling-100,gaussian-10db" in err and "unknown condition 'gaussian-10db'" in err


def _hand_made_drive(tmp_path, steps: int, pause: slice = slice(0, 0)):
    """Two identical straight drives of ``steps`` steps at 0.3 m/s in test_map's corner, standing
    still over ``pause``, saved as a trajectory set; (its path, its three goals)."""
    import numpy as np

    from gr_drl_ros.evaluation.trajectories import TrajectorySet

    dt = 0.1
    t = np.arange(steps) * dt
    cmd = np.tile([0.3, 0.0], (steps, 1))
    cmd[pause] = 0.0
    x = -4.0 + np.concatenate([[0.0], np.cumsum(cmd[:-1, 0] * dt)])
    pose = np.column_stack([x, np.full(steps, -4.2), np.zeros(steps)])
    goals = np.array([[2.0, -4.2], [-3.0, -2.0], [-4.0, 0.0]])
    ts = TrajectorySet(world="hand_made", goal_names=["A", "B", "C"], goals=goals, dt=dt, seeds=np.array([3, 4]),
                       true_goal=np.array([0, 0]), event=np.array([1, 1]), offsets=np.array([0, steps, 2 * steps]),
                       t=np.concatenate([t, t]), pose=np.vstack([pose, pose]),
                       ranges=np.full((2 * steps, 180), 2.5, np.float32),
                       prev_cmd=np.vstack([[0.0, 0.0], cmd[:-1]] * 2), cmd=np.vstack([cmd, cmd]),
                       moving=np.full((2 * steps, 0, 2), np.nan), meta={})
    path = tmp_path / "drive.npz"
    ts.save(path)
    return path, goals


def _sweep_and_study(tmp_path, steps: int, pause: slice, config, condition: str):
    """The hand-made drive (:func:`_hand_made_drive`) as a sweep job sees it with ``config`` under
    ``condition`` and as the study sees it: (trajectories, the job's setup, the condition, its
    index, the shipped policy, the study's observed set)."""
    from gr_drl_ros import paths
    from gr_drl_ros.core.td3 import load_policy
    from gr_drl_ros.evaluation import measures_study as ms
    from gr_drl_ros.evaluation.conditions import condition_from_name
    from gr_drl_ros.evaluation.jobs import WorldSetup
    from gr_drl_ros.evaluation.trajectories import TrajectorySet
    from sim_bridge.world_config import load_world

    path, goals = _hand_made_drive(tmp_path, steps, pause)
    ts = TrajectorySet.load(path)
    setup = WorldSetup("hand_made", str(path), load_world("test_map").source, str(paths.default_model()),
                       tuple(map(tuple, goals)), (("maxutil", config),))
    cond = condition_from_name(condition)
    index = ms.condition_indices([cond])[0]
    return ts, setup, cond, index, load_policy(paths.default_model()), ms.Observed(ts, cond, index)


def test_under_a_noisy_condition_the_critic_scores_the_sweeps_noisy_observations(tmp_path):
    """A GR_DRL candidate of measures_study --conditions scores the values the sweep's filter
    delivers (same seeds), so its running scores are the sweep job's, forgetting included, and
    differ from the scores of the recorded values."""
    import numpy as np

    from gr_drl_ros.core.recognizer import RecognizerConfig
    from gr_drl_ros.evaluation import measures_study as ms
    from gr_drl_ros.evaluation.jobs import clear_worker_cache, trial_posteriors
    from sim_bridge.world_config import load_world

    steps = 40
    ts, setup, cond, index, policy, observed = _sweep_and_study(
        tmp_path, steps, slice(0, 0), RecognizerConfig(measure="maxutil", forgetting=0.7, hold_below=0.0,
                                                    distance_weight=0.0, advantage_weight=0.0),
        "gaussian-10db-50")
    study = ms.running_parts(policy, ts, "maxutil", 1.0, forgetting=0.7, observed=observed)
    as_recorded = ms.running_parts(policy, ts, "maxutil", 1.0, forgetting=0.7)
    clear_worker_cache()
    try:
        for i in range(len(ts)):
            job = trial_posteriors(setup, i, cond, index, ("maxutil",))
            assert 0 < job.delivered.sum() < steps
            np.testing.assert_array_equal(study.delivered[i], job.delivered)
            np.testing.assert_allclose(study.parts[i][0], job.running["maxutil"], rtol=1e-9, atol=1e-9)
            assert not np.allclose(as_recorded.parts[i][0], job.running["maxutil"])
        # beside the cost baseline (fmm+maxutil) the critic's part keeps the forgetting it is fitted at
        parts_for = ms._candidate_parts(policy, "fmm+maxutil")
        mixed, plain = (parts_for(load_world("test_map"), observed, 1.0, f) for f in (0.7, 0.0))
        for i in range(len(ts)):
            np.testing.assert_allclose(mixed.parts[i][1], study.parts[i][0], rtol=1e-9, atol=1e-9)
            np.testing.assert_array_equal(mixed.parts[i][0], plain.parts[i][0])  # the same cost part
            assert not np.allclose(plain.parts[i][1], study.parts[i][0])
    finally:
        clear_worker_cache()


def test_a_fitted_hold_is_the_sweeps_hold(tmp_path):
    """With ``hold_below`` the study's running scores of a drive with a pause are the sweep job's
    under the same setting (the held steps leave them as they are), and differ without it."""
    import numpy as np

    from gr_drl_ros.core.recognizer import RecognizerConfig
    from gr_drl_ros.evaluation import measures_study as ms
    from gr_drl_ros.evaluation.jobs import clear_worker_cache, trial_posteriors

    config = RecognizerConfig(measure="maxutil", forgetting=0.3, hold_below=0.01, distance_weight=0.0,
                              advantage_weight=0.0)
    ts, setup, cond, index, policy, observed = _sweep_and_study(tmp_path, 40, slice(12, 24), config, "sampling-30")
    parts_for = ms._candidate_parts(policy, "maxutil")
    held, moving = (parts_for(None, observed, 1.0, 0.3, h) for h in (0.01, 0.0))
    clear_worker_cache()
    try:
        for i in range(len(ts)):
            job = trial_posteriors(setup, i, cond, index, ("maxutil",))
            np.testing.assert_allclose(held.parts[i][0], job.running["maxutil"], rtol=1e-9, atol=1e-9)
            run = held.parts[i][0]
            np.testing.assert_array_equal(run[12:24], np.broadcast_to(run[11], run[12:24].shape))
            assert not np.allclose(moving.parts[i][0][12:24], run[12:24])
    finally:
        clear_worker_cache()


def test_a_bad_hold_is_refused_naming_it(capsys):
    from gr_drl_ros.evaluation.measures_study import main

    assert main(["--hold", "0,-0.1", "--candidates", "maxutil"]) == 2
    err = capsys.readouterr().err
    assert "--hold 0,-0.1" in err and "hold_below" in err


def test_pose_terms_beside_the_critic_are_the_floors_costs(tmp_path):
    """``maxutil+heading`` / ``maxutil+nearest``: part 0 is the default measure's running score,
    part 1 the floor's negated pose cost; ``geoheading`` (against the fast-marching path
    direction) is the plain heading error where the way to a goal is the straight line, and
    stays near it off the line in open space."""
    import numpy as np

    from gr_drl_ros import paths
    from gr_drl_ros.core.td3 import load_policy
    from gr_drl_ros.evaluation import measures_study as ms
    from gr_drl_ros.evaluation.trajectories import TrajectorySet
    from sim_bridge.world_config import load_world

    path, goals = _hand_made_drive(tmp_path, 20)
    ts, world = TrajectorySet.load(path), load_world("test_map")
    policy = load_policy(paths.default_model())
    obs = ms.Observed(ts)
    plain = ms.running_parts(policy, ts, "maxutil", 1.0, forgetting=0.3)
    for floor in ("heading", "nearest"):
        both = ms._candidate_parts(policy, f"maxutil+{floor}")(world, obs, 1.0, 0.3)
        ref = ms.reference_parts(ts, floor, obs)
        for i in range(len(ts)):
            assert both.parts[i].shape == (2, 20, 3)
            np.testing.assert_allclose(both.parts[i][0], plain.parts[i][0])
            np.testing.assert_allclose(both.parts[i][1], ref.parts[i][0])
    x = ts.trial(0)["pose"][:, 0]
    np.testing.assert_allclose(ms.reference_parts(ts, "nearest").parts[0][0][:, 0], -(goals[0, 0] - x))
    geo = ms._candidate_parts(policy, "geoheading")(world, obs, 1.0).parts[0][0]
    heading = ms.reference_parts(ts, "heading").parts[0][0]
    assert np.all(np.abs(geo[:, 0]) < 0.05)  # goal A straight ahead along free floor
    np.testing.assert_allclose(geo[:, 1:], heading[:, 1:], atol=0.15)
    assert np.all(geo[:, 2] < geo[:, 1])  # C, straight up, is further off the heading than B


def _scores(margins_and_truths):
    """Hand-made study scores: one two-goal trial of 10 steps per (margin, true goal), its
    running score ``margin`` for goal 0 at every step, read at every step."""
    import numpy as np
    from types import SimpleNamespace

    from gr_drl_ros.evaluation.study_scoring import TrialScores

    sc = object.__new__(TrialScores)
    sc.parts = [np.broadcast_to([[m, 0.0]], (1, 10, 2)).astype(float) for m, _ in margins_and_truths]
    sc.rows = [np.arange(10)] * len(sc.parts)
    sc.ts = SimpleNamespace(true_goal=np.array([g for _, g in margins_and_truths]))
    return sc


def test_the_fit_mixes_in_the_prior_only_where_the_measure_is_surely_wrong():
    """A fit over ``prior_mix`` keeps 0 when no trial is confidently wrong, and takes a mix,
    at a lower loss than any temperature alone, when one is; the loss at a mix is the mixed
    posterior's."""
    import numpy as np

    from gr_drl_ros.evaluation import study_scoring as ss

    mixes = (0.0, 0.05, 0.2)
    right = _scores([(20.0, 0)] * 8 + [(2.0, 0)] * 2)
    t, w, loss, mix = ss.fit([right], False, mixes)
    assert mix == 0.0 and w == 1.0
    wrong = _scores([(20.0, 0)] * 8 + [(2.0, 0)] * 2 + [(20.0, 1)])
    t0, _, loss0, mix0 = ss.fit([wrong], False, (0.0,))
    t1, _, loss1, mix1 = ss.fit([wrong], False, mixes)
    assert mix0 == 0.0 and mix1 > 0.0 and loss1 < loss0 - 0.01
    p = ss.posterior(wrong.parts[10], t1, 1.0, False, mix1)[:, 1]
    assert np.all(p >= mix1 / 2)
    expected = np.mean([-np.log(ss.posterior(parts, t1, 1.0, False, mix1)[:, int(g)])
                        for parts, g in zip(wrong.parts, wrong.ts.true_goal)])
    np.testing.assert_allclose(ss.mean_log_loss([wrong], t1, 1.0, False, mix1), expected, rtol=1e-12)


def test_a_bad_prior_mix_is_refused_naming_it(capsys):
    from gr_drl_ros.evaluation.measures_study import main

    assert main(["--prior-mix", "0,1", "--candidates", "maxutil"]) == 2
    err = capsys.readouterr().err
    assert "--prior-mix 0,1" in err and "[0, 1)" in err


def test_the_joint_fit_finds_the_weights_the_trials_were_drawn_with():
    """:func:`fit_joint` on trials whose true goals are drawn from a conditional logit with known
    weights (temperature 4, part 1 weighing 2.5 and part 2 weighing 0.8 per unit of part 0, parts
    on scales far apart) gives those weights back, at a lower tuning loss than the grid fit of
    part 0 alone; a part that says nothing of the truth gets a weight near 0."""
    import numpy as np
    from types import SimpleNamespace

    from gr_drl_ros.evaluation import study_scoring as ss

    rng = np.random.default_rng(7)
    T, k1, k2, G = 4.0, 2.5, 0.8, 3

    def drawn(n_trials: int, noise_part: bool) -> ss.TrialScores:
        sc = object.__new__(ss.TrialScores)
        sc.parts, truths = [], []
        for _ in range(n_trials):
            p = np.stack([rng.normal(0, 8.0, (10, G)), rng.normal(0, 1.0, (10, G)), rng.normal(0, 50.0, (10, G))])
            z = (p[0] + k1 * p[1] + (0.0 if noise_part else k2) * p[2]) / T
            prob = np.exp(z[-1] - z[-1].max())
            truths.append(rng.choice(G, p=prob / prob.sum()))
            # every row of the trial says what its last does: the truth is drawn once per trial
            sc.parts.append(np.broadcast_to(p[:, -1:, :], p.shape).copy())
        sc.rows = [np.arange(10)] * n_trials
        sc.ts = SimpleNamespace(true_goal=np.array(truths))
        return sc

    sets = [drawn(1500, False), drawn(1500, False)]
    t, (w1, w2), loss = ss.fit_joint(sets)
    assert t == pytest.approx(T, rel=0.15) and w1 == pytest.approx(k1, rel=0.15) and w2 == pytest.approx(k2, rel=0.15)
    alone = [object.__new__(ss.TrialScores) for _ in sets]
    for a, s in zip(alone, sets):
        a.parts, a.rows, a.ts = [p[:1] for p in s.parts], s.rows, s.ts
    assert loss < ss.fit(alone, False)[2] - 0.05
    # the reported loss is the posterior's at the fitted weights
    np.testing.assert_allclose(ss.mean_log_loss(sets, t, (w1, w2), False), loss, rtol=1e-6)
    _, (_, w_noise), _ = ss.fit_joint([drawn(3000, True)])
    assert abs(w_noise) < 0.1 * k2
