"""The critic measures ``boltzmann``, ``progress``, ``progress_facing`` and the mixtures on
hand-made critics whose Q is a known function of the goal distance, bearing and action, so
every score has a closed form; the action grid; the batched grid evaluation against the
critic itself; settings validation. No ROS."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from gr_drl_ros.core.recognizer import (MEASURES, Observation, Recognizer, RecognizerConfig, _q_many,
                                        action_grid, measure_parts, observations_to_arrays,
                                        posteriors_from_scores, score_batch, score_states)
from gr_drl_ros.core.state import StateSpec, build_states, cmd_to_action, laser_sectors
from gr_drl_ros.core.td3 import TD3, TD3Config, Actor, Critic, Policy, load_policy

SPEC = StateSpec()
GOALS = np.array([[4.0, 0.0], [0.0, 4.0], [-4.0, 0.0]])
# Q(s, a) = A + B (1 - d / dist_scale) + C (cos(bearing) + 1) + GAMMA a_v, in both heads
A, B, C, GAMMA = 50.0, 8.0, 3.0, 2.0


def handmade(b: float = B, c: float = C, gamma: float = GAMMA) -> Policy:
    """A policy whose critic computes Q above exactly (every ReLU stays in its linear part)
    and whose actor always answers a = (0, 0)."""
    dim, h = SPEC.dim, 4
    actor, critic = Actor(dim, 2, h, h), Critic(dim, 2, h, h)
    with torch.no_grad():
        for p in list(actor.parameters()) + list(critic.parameters()):
            p.zero_()
        for s_l, c_l, q_l in ((critic.s1, critic.c1, critic.q1), (critic.s2, critic.c2, critic.q2)):
            s_l.weight[0, SPEC.sectors] = -1.0  # h0 = 1 - d / dist_scale (>= 0: d is clipped to 1)
            s_l.bias[0] = 1.0
            s_l.weight[1, SPEC.sectors + 1] = 1.0  # h1 = cos(bearing) + 1 (>= 0)
            s_l.bias[1] = 1.0
            c_l.weight[0, 0], c_l.weight[0, 1], c_l.weight[0, h] = b, c, gamma
            c_l.bias[0] = 10.0  # > gamma: the unit stays positive for every a_v in [-1, 1]
            q_l.weight[0, 0] = 1.0
            q_l.bias[0] = A - 10.0
    actor.eval().requires_grad_(False)
    critic.eval().requires_grad_(False)
    return Policy(actor, critic, SPEC, TD3Config(hidden1=h, hidden2=h), {}, "handmade")


def q_known(pose, goal, a_v: float = 0.0, b: float = B, c: float = C, gamma: float = GAMMA) -> float:
    d = math.hypot(goal[0] - pose[0], goal[1] - pose[1])
    bearing = math.atan2(goal[1] - pose[1], goal[0] - pose[0]) - pose[2]
    return A + b * (1.0 - min(d / SPEC.dist_scale, 1.0)) + c * (math.cos(bearing) + 1.0) + gamma * a_v


def obs(t: float, pose, cmd=(0.25, 0.0)) -> Observation:
    return Observation(t, tuple(pose), np.full(SPEC.beams, 3.0), (0.25, 0.0), tuple(cmd))


@pytest.fixture(scope="module")
def random_policy(tmp_path_factory):
    path = tmp_path_factory.mktemp("model") / "random.pt"
    TD3(StateSpec(), TD3Config(hidden1=32, hidden2=24), seed=5).save(path)
    return load_policy(path)


def test_the_handmade_critic_is_the_known_function():
    pol = handmade()
    pose = (0.3, -0.2, 0.4)
    s = torch.as_tensor(build_states(laser_sectors(np.full(SPEC.beams, 3.0), SPEC), np.array(pose),
                                     np.array([0.25, 0.0]), GOALS, SPEC))
    a = torch.tensor([[0.6, -0.3]] * len(GOALS))
    q1, q2 = pol.critic(s, a)
    want = [q_known(pose, g, 0.6) for g in GOALS]
    np.testing.assert_allclose(q1[:, 0].numpy(), want, rtol=1e-5)
    np.testing.assert_allclose(q2[:, 0].numpy(), want, rtol=1e-5)


@pytest.mark.parametrize("weight", [0.0, 0.7, 4.0])
def test_maxutil_with_the_advantage_is_the_known_q_plus_the_known_advantage(weight):
    """On the hand-made critic the actor answers a = (0, 0), so Q1's advantage is GAMMA a_v: each
    score is Q(s, a) + weight GAMMA a_v, summed over the observations (forgetting 0)."""
    pol = handmade()
    stream = [obs(0.1 * k, (0.3 * k, 0.1 * k, 0.2 - 0.1 * k), (0.1 + 0.05 * k, 0.3)) for k in range(6)]
    cfg = RecognizerConfig(measure="maxutil", forgetting=0.0, hold_below=0.0, distance_weight=0.0,
                           own_actor_prior=0.0, advantage_weight=weight)
    rec = Recognizer(pol, GOALS, cfg)
    for o in stream:
        rec.update(o)
    a_v = [float(cmd_to_action(np.array(o.cmd), SPEC)[0]) for o in stream]
    want = [sum(q_known(o.pose, g, av) + weight * GAMMA * av for o, av in zip(stream, a_v)) for g in GOALS]
    np.testing.assert_allclose(rec.scores, want, rtol=1e-5, atol=1e-4)
    # other measures ignore it; a negative or non-finite weight is refused
    assert RecognizerConfig(measure="likelihood", advantage_weight=weight).advantage == 0.0
    assert cfg.advantage == weight
    for bad in (-1.0, float("nan")):
        with pytest.raises(ValueError, match="advantage_weight"):
            RecognizerConfig(advantage_weight=bad)


def test_action_grid_covers_the_actor_square():
    g = action_grid(11)
    assert g.shape == (121, 2) and g.dtype == np.float32
    assert g.min() == -1.0 and g.max() == 1.0
    assert len({tuple(r) for r in g.round(6).tolist()}) == 121
    np.testing.assert_allclose(np.unique(g[:, 0]), np.linspace(-1, 1, 11), atol=1e-7)
    with pytest.raises(ValueError, match="action_grid"):
        action_grid(1)


@pytest.mark.parametrize("head", ["q1", "min"])
def test_grid_pass_equals_the_critic_row_by_row(random_policy, head):
    rng = np.random.default_rng(0)
    s = torch.as_tensor(rng.uniform(-1, 1, (7, SPEC.dim)).astype(np.float32))
    grid = torch.as_tensor(action_grid(5))
    got = _q_many(random_policy, s, grid, head)
    for k in range(grid.shape[0]):
        a = grid[k].expand(7, 2)
        q1, q2 = random_policy.critic(s, a)
        want = q1[:, 0] if head == "q1" else torch.minimum(q1, q2)[:, 0]
        torch.testing.assert_close(got[:, k], want, rtol=1e-5, atol=1e-5)


@pytest.mark.parametrize("beta", [0.2, 1.0, 4.0])
def test_boltzmann_normalises_to_one_over_the_action_grid(random_policy, beta):
    """exp(score) summed over every grid action, taken as the observed action, is 1 per goal."""
    pose = np.array([0.5, -1.0, 0.3])
    s = build_states(laser_sectors(np.linspace(0.5, 6.0, SPEC.beams), SPEC), pose, np.array([0.2, 0.1]), GOALS, SPEC)
    grid = action_grid(7)
    states = np.broadcast_to(s, (len(grid), *s.shape))
    sc = score_states(random_policy, states, grid, "boltzmann", beta=beta, grid_size=7)
    assert sc.shape == (len(grid), len(GOALS)) and np.all(sc <= 0)
    np.testing.assert_allclose(np.exp(sc).sum(0), 1.0, rtol=1e-5)


def test_boltzmann_has_the_closed_form_of_a_critic_linear_in_the_action():
    """Q = q0(s) + gamma a_v: log P(a) = beta gamma a_v - log(n sum_k exp(beta gamma u_k)), the
    same for every goal (q0 cancels: the state's worth for g says nothing about the action)."""
    pol, beta, n = handmade(), 0.7, 11
    u = np.linspace(-1, 1, n)
    cmd = (0.4, 0.3)
    a_v = float(cmd_to_action(np.array(cmd), SPEC)[0])
    want = beta * GAMMA * a_v - math.log(n * np.exp(beta * GAMMA * u).sum())
    rec = Recognizer(pol, GOALS, RecognizerConfig(measure="boltzmann", beta=beta, action_grid=n))
    rec.update(obs(0.0, (0.0, 0.0, 0.0), cmd))
    np.testing.assert_allclose(rec.scores, want, rtol=1e-5)


def test_boltzmann_prefers_the_goal_whose_q_rises_with_the_observed_action():
    """A critic in which driving forward is worth much more when facing the goal (a second unit
    relu(4 (cos(bearing) + 1) + 3 a_v - 6)): a robot driving forward at full speed towards G1
    ranks G1 first; G3, behind, has a Q flat in the action (uniform, log 1/121)."""
    pol = handmade(gamma=0.0)
    with torch.no_grad():
        for c_l in (pol.critic.c1, pol.critic.c2):
            c_l.weight[1, 1], c_l.weight[1, 4] = 4.0, 3.0
            c_l.bias[1] = -6.0
        for q_l in (pol.critic.q1, pol.critic.q2):
            q_l.weight[0, 1] = 1.0
    rec = Recognizer(pol, GOALS, RecognizerConfig(measure="boltzmann", beta=1.0, action_grid=11, forgetting=0.0))
    for k in range(5):
        rec.update(obs(0.1 * k, (0.05 * k, 0.0, 0.0), (0.5, 0.0)))
    assert int(np.argmax(rec.posterior)) == 0, rec.scores
    np.testing.assert_allclose(rec.scores[2], 5 * -math.log(121), rtol=1e-5)


def test_progress_is_the_known_value_difference_and_positive_towards_the_goal_approached():
    pol = handmade()
    poses = [(0.1 * k, 0.0, 0.0) for k in range(6)]  # straight at G1, away from G3
    rec = Recognizer(pol, GOALS, RecognizerConfig(measure="progress", forgetting=0.0))
    for k, p in enumerate(poses):
        rec.update(obs(0.1 * k, p))
        if k == 0:
            np.testing.assert_allclose(rec.last_step_scores, 0.0)
    want = [q_known(poses[-1], g) - q_known(poses[0], g) for g in GOALS]
    np.testing.assert_allclose(rec.scores, want, rtol=1e-4, atol=1e-4)
    assert rec.last_step_scores[0] > 0 > rec.last_step_scores[2]
    np.testing.assert_allclose(rec.last_step_scores[0], B * 0.1 / SPEC.dist_scale, rtol=1e-3)
    assert int(np.argmax(rec.posterior)) == 0


def test_turning_in_place_moves_progress_but_not_progress_facing():
    """A robot turning on the spot towards G2 makes no progress to any goal; a V that values
    facing a goal credits G2 anyway, the facing variant does not."""
    pol = handmade()
    turn = [(0.0, 0.0, 0.3 * k) for k in range(6)]
    plain = Recognizer(pol, GOALS, RecognizerConfig(measure="progress", forgetting=0.0))
    facing = Recognizer(pol, GOALS, RecognizerConfig(measure="progress_facing", forgetting=0.0))
    for k, p in enumerate(turn):
        plain.update(obs(0.1 * k, p, (0.0, 1.0)))
        facing.update(obs(0.1 * k, p, (0.0, 1.0)))
    want = [C * (math.cos(math.atan2(g[1], g[0]) - 1.5) - math.cos(math.atan2(g[1], g[0]))) for g in GOALS]
    np.testing.assert_allclose(plain.scores, want, rtol=1e-4, atol=1e-4)
    assert int(np.argmax(plain.scores)) == 1
    np.testing.assert_allclose(facing.scores, 0.0, atol=1e-4)


def test_progress_sums_to_the_value_change_whatever_is_delivered():
    """Without forgetting, the running progress is V(last delivered) - V(first delivered)."""
    pol = handmade()
    stream = [obs(0.1 * k, (0.1 * k, 0.05 * k, 0.1 * k)) for k in range(20)]
    arr = observations_to_arrays(stream)
    steps = score_batch(pol, arr["ranges"], arr["poses"], arr["prev_cmds"], arr["cmds"], GOALS, "progress")
    assert steps.shape == (20, 2, len(GOALS))
    mask = np.zeros(20, bool)
    mask[[2, 3, 9, 15]] = True
    running, _ = posteriors_from_scores(steps, RecognizerConfig(measure="progress", forgetting=0.0,
                                                                distance_weight=0.0), mask, arr["cmds"])
    want = [q_known(stream[15].pose, g) - q_known(stream[2].pose, g) for g in GOALS]
    np.testing.assert_allclose(running[-1], want, rtol=1e-4, atol=1e-4)
    np.testing.assert_allclose(running[:2], 0.0)  # the prior before the first delivered step


@pytest.mark.parametrize("action", ["likelihood", "boltzmann"])
@pytest.mark.parametrize("weight", [0.0, 0.5, 3.0])
def test_a_mixture_is_the_action_measure_plus_the_weighted_progress(random_policy, action, weight):
    stream = [obs(0.1 * k, (0.1 * k, -0.05 * k, 0.2 * k), (0.3, 0.4 - 0.1 * k)) for k in range(8)]
    parts = {}
    for m in (action, "progress", f"{action}+progress"):
        rec = Recognizer(random_policy, GOALS, RecognizerConfig(measure=m, progress_weight=weight))
        for o in stream:
            rec.update(o)
        parts[m] = rec.scores
    np.testing.assert_allclose(parts[f"{action}+progress"], parts[action] + weight * parts["progress"],
                               rtol=1e-5, atol=1e-5)


def test_floor_applies_to_the_action_part_only(random_policy):
    stream = [obs(0.1 * k, (0.2 * k, 0.0, 0.0), (0.05, -0.9)) for k in range(6)]
    cfg = RecognizerConfig(measure="likelihood+progress", score_floor=0.5, sigma=0.05, progress_weight=1.0,
                           forgetting=0.0)
    mixed, lik, prog = (Recognizer(random_policy, GOALS, c) for c in
                        (cfg, RecognizerConfig(measure="likelihood", score_floor=0.5, sigma=0.05, forgetting=0.0),
                         RecognizerConfig(measure="progress", forgetting=0.0)))
    for o in stream:
        for r in (mixed, lik, prog):
            r.update(o)
    assert np.all(lik.scores >= -0.5 * 6 - 1e-9) and cfg.floor == 0.5
    np.testing.assert_allclose(mixed.scores, lik.scores + prog.scores, rtol=1e-5, atol=1e-5)
    assert RecognizerConfig(measure="progress", score_floor=0.5).floor == 0.0


def test_a_reset_forgets_the_previous_value():
    pol = handmade()
    rec = Recognizer(pol, GOALS, RecognizerConfig(measure="progress", forgetting=0.0))
    rec.update(obs(0.0, (0.0, 0.0, 0.0)))
    rec.update(obs(0.1, (1.0, 0.0, 0.0)))
    rec.set_goals(GOALS[:2])
    rec.update(obs(0.2, (2.0, 0.0, 0.0)))
    np.testing.assert_allclose(rec.scores, 0.0)  # the first observation after a reset has no progress
    rec.configure(RecognizerConfig(measure="progress", progress_weight=2.0))  # a scoring setting: restarts
    assert rec.n_updates == 0


def test_measure_names_and_settings_are_validated():
    assert measure_parts("likelihood+progress_facing") == ("likelihood", "progress_facing")
    assert measure_parts("progress") == (None, "progress")
    assert measure_parts("boltzmann") == ("boltzmann", None)
    assert len(set(MEASURES)) == len(MEASURES)
    for bad in ("maxutil+progress", "progress+likelihood", "boltzman", ""):
        with pytest.raises(ValueError, match="measure"):
            RecognizerConfig(measure=bad)
    for kw, match in (({"beta": 0.0}, "beta"), ({"beta": float("nan")}, "beta"), ({"action_grid": 1}, "action_grid"),
                      ({"action_grid": 3.5}, "action_grid"), ({"action_grid": True}, "action_grid"),
                      ({"progress_weight": -1.0}, "progress_weight")):
        with pytest.raises(ValueError, match=match):
            RecognizerConfig(**kw)


def test_offline_shapes_are_checked(random_policy):
    with pytest.raises(ValueError, match=r"\(T, 2, G\)"):
        posteriors_from_scores(np.zeros((5, 3)), RecognizerConfig(measure="progress", forgetting=0.0))
    with pytest.raises(ValueError, match=r"\(T, G\)"):
        posteriors_from_scores(np.zeros((5, 2, 3)), RecognizerConfig(measure="likelihood"))
