"""The own-actor check (``own_actor_prior``): a robot that drives with the model's own actor is
recognised from its commands and gets the actor's exact answer; any other robot gets the
measure's posterior after its first observation; online equals offline through the decision;
the offline path runs the actor no further than the decision; settings are validated. No ROS."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from gr_drl_ros.core import own_actor
from gr_drl_ros.core.recognizer import Observation, Recognizer, RecognizerConfig, checked_posteriors, score_batch
from gr_drl_ros.core.state import StateSpec, action_to_cmd, build_state
from gr_drl_ros.core.td3 import TD3, TD3Config, load_policy

GOALS = np.array([[3.0, 0.5], [0.5, 3.0], [-2.5, -1.0]])


@pytest.fixture(scope="module")
def policy(tmp_path_factory):
    """A random critic and an actor that steers at the goal: omega = tanh(2 sin(bearing) -
    3 previous v), v = tanh(cos(bearing)), omega also turning against the previous v, so every goal asks for
    its own command and the command depends on the one before."""
    path = tmp_path_factory.mktemp("model") / "m.pt"
    TD3(StateSpec(), TD3Config(hidden1=32, hidden2=24), seed=7).save(path)
    p = load_policy(path)
    a, k = p.actor, p.spec.sectors
    with torch.no_grad():
        for layer in (a.l1, a.l2, a.l3):
            layer.weight.zero_()
            layer.bias.zero_()
        a.l1.weight[0, k + 2], a.l1.weight[1, k + 2] = 1.0, -1.0  # relu(sin), relu(-sin)
        a.l1.weight[2, k + 1], a.l1.weight[3, k + 1] = 1.0, -1.0  # relu(cos), relu(-cos)
        a.l1.weight[4, k + 3] = 1.0  # relu(previous v): the command depends on the one before
        for i in range(5):
            a.l2.weight[i, i] = 1.0
        a.l3.weight[0, 2], a.l3.weight[0, 3] = 1.0, -1.0  # v: cos
        a.l3.weight[1, 0], a.l3.weight[1, 1], a.l3.weight[1, 4] = 2.0, -2.0, -3.0  # omega: 2 sin - 3 previous v
    return p


def _drive(policy, goal: int, steps: int = 40, offset=(0.0, 0.0), seed: int = 0, away: float = 0.0) -> list[Observation]:
    """A robot commanding the actor's action for ``goal`` (plus ``offset``, and ``away``
    towards the middle of the command square, in actor units) at every observation, along a
    seeded wandering path."""
    rng = np.random.default_rng(seed)
    spec = policy.spec
    pose, prev = np.array([0.0, 0.0, 0.3]), np.zeros(2)
    out = []
    for i in range(steps):
        # a smooth scan (the laser check leaves it as it is)
        ranges = 3.0 + 1.5 * np.sin(np.linspace(0.0, 3.0, spec.beams) + rng.uniform(0.0, 6.0))
        with torch.no_grad():
            s = torch.from_numpy(build_state(ranges, pose, prev, GOALS[goal], spec)[None])
            a = policy.actor(s).numpy()[0].astype(np.float64)
        cmd = action_to_cmd(np.clip(a + offset - away * np.sign(a), -1.0, 1.0), spec)
        out.append(Observation(0.1 * i, tuple(pose), ranges, tuple(prev), tuple(cmd)))
        pose = pose + np.array([0.1 * math.cos(pose[2]), 0.1 * math.sin(pose[2]), 0.05 * rng.normal()])
        prev = cmd
    return out


def _online(policy, obs, cfg):
    rec = Recognizer(policy, GOALS, cfg)
    return np.stack([rec.update(o) for o in obs]), rec


def _offline(policy, obs, cfg, delivered=None):
    arr = {k: np.array([getattr(o, k) for o in obs], dtype=np.float64) for k in ("pose", "prev_cmd", "cmd")}
    ranges = np.stack([o.ranges for o in obs])
    step = score_batch(policy, ranges, arr["pose"], arr["prev_cmd"], arr["cmd"], GOALS, cfg.measure,
                       advantage_weight=cfg.advantage)
    return checked_posteriors(policy, step, ranges, arr["pose"], arr["prev_cmd"], arr["cmd"], GOALS, cfg, delivered)[1]


@pytest.mark.parametrize("goal", [0, 1, 2])
def test_the_own_actor_is_recognised_and_gets_the_actors_answer(policy, goal):
    post, rec = _online(policy, _drive(policy, goal), RecognizerConfig())
    assert rec.own_actor_probability > 0.999
    assert post[-1].argmax() == goal and post[-1, goal] > 0.999
    assert post[2].argmax() == goal  # after three observations already


def test_another_robot_gets_the_measures_posterior_from_its_third_observation(policy):
    obs = _drive(policy, 1, away=0.3)
    with_check, rec = _online(policy, obs, RecognizerConfig())
    without, _ = _online(policy, obs, RecognizerConfig(own_actor_prior=0.0))
    assert rec.own_actor_probability == 0.0
    # the first observation is not weighed (its prev_cmd may be assumed): P_own is the prior
    np.testing.assert_allclose(with_check[0], 0.5 * without[0] + 0.5 / len(GOALS), rtol=0, atol=1e-12)
    np.testing.assert_allclose(with_check[1], without[1], rtol=0, atol=1e-8)  # P_own about 1e-9 after one
    np.testing.assert_array_equal(with_check[2:], without[2:])


def test_a_drive_joined_late_is_still_the_own_actors(policy):
    """The recogniser joins a drive under way: its first observation has prev_cmd (0, 0), not
    the command in force; that observation is not weighed, the next ones are."""
    obs = _drive(policy, 0, steps=30, seed=5)[10:]
    first = obs[0]
    obs[0] = Observation(first.t, first.pose, first.ranges, (0.0, 0.0), first.cmd)
    # one goal: no other goal's command can stand in for the one the assumed prev_cmd spoils
    rec = Recognizer(policy, GOALS[:1], RecognizerConfig())
    for o in obs:
        rec.update(o)
    assert rec.own_actor_probability > 0.999


def test_a_robot_close_to_the_actor_but_not_it_is_decided_against_soon(policy):
    # 0.25 actor units off the actor's commands: inside the measure's likelihood width (0.3)
    obs = _drive(policy, 0, away=0.25)
    _, rec = _online(policy, obs[:10], RecognizerConfig())
    assert rec.own_actor_probability == 0.0


@pytest.mark.parametrize("robot", ["own", "other", "switching"])
def test_online_equals_offline_through_the_decision(policy, robot):
    obs = _drive(policy, 2, steps=50, seed=3)
    if robot != "own":
        other = _drive(policy, 2, steps=50, seed=3, offset=(0.12, 0.08))
        obs = obs[:12] + other[12:] if robot == "switching" else other
    # a robot that stands still now and then (held) and steps the filter does not deliver
    obs = [Observation(o.t, o.pose, o.ranges, o.prev_cmd, (0.0, 0.0)) if i % 9 == 4 else o for i, o in enumerate(obs)]
    delivered = np.ones(len(obs), bool)
    delivered[[1, 7, 8, 20, 33]] = False
    cfg = RecognizerConfig()
    rec = Recognizer(policy, GOALS, cfg)
    online = []
    for o, d in zip(obs, delivered):
        if d:
            rec.update(o)
        online.append(rec.posterior)
    # the actor's batch sizes differ (one observation against a whole run): float rounding only
    np.testing.assert_allclose(np.stack(online), _offline(policy, obs, cfg, delivered), rtol=0, atol=1e-6)


def test_the_offline_check_runs_the_actor_no_further_than_its_decision():
    G, T = 3, 300
    counted = np.ones(T, bool)
    asked = []

    def rows(block):
        asked.extend(block.tolist())
        d = np.full((len(block), G), -5.0)  # far worse than the other-robot model (-log 4) each step
        return d

    out = own_actor.offline_log_density(rows, T, G, counted, 0.5, np.full(G, -math.log(G)))
    w, _ = own_actor.parts(out, counted, 0.5, np.full(G, -math.log(G)))
    first = int(np.flatnonzero(w == 0.0)[0])
    assert 0 < first < 16 and max(asked) < 16 and np.all(out[first + 1:] == 0.0)


def test_the_checks_probability_follows_bayes_rule():
    G = 2
    d = np.array([[1.0, -3.0], [0.5, -2.0]])
    w, p = own_actor.parts(d, np.ones(2, bool), 0.2, np.log([0.5, 0.5]))
    ev_own = np.log(0.5 * np.exp(1.5) + 0.5 * np.exp(-5.0))
    want = 1.0 / (1.0 + math.exp(-(math.log(0.2 / 0.8) + ev_own + 2 * math.log(4.0))))
    assert w[1] == pytest.approx(want, rel=1e-12)
    assert p[1, 0] == pytest.approx(math.exp(1.5) / (math.exp(1.5) + math.exp(-5.0)), rel=1e-12)
    assert G == p.shape[1]


@pytest.mark.parametrize("kw, match", [({"own_actor_prior": 1.0}, "own_actor_prior"),
                                       ({"own_actor_prior": -0.1}, "own_actor_prior"),
                                       ({"own_actor_prior": float("nan")}, "own_actor_prior"),
                                       ({"own_actor_sigma": 0.0}, "own_actor_sigma"),
                                       ({"own_actor_sigma": float("inf")}, "own_actor_sigma")])
def test_bad_check_settings_are_refused_by_name(kw, match):
    with pytest.raises(ValueError, match=match):
        RecognizerConfig(**kw)


def test_the_node_says_each_decision_once_per_run():
    from gr_drl_ros.nodes.recognizer_outputs import own_actor_note

    said, lines = None, []
    for p in (0.5, 0.995, 0.999, 1.0):
        text, said = own_actor_note(p, 3, "maxutil", said)
        lines.append(text)
    assert lines[0] is None and "drives with this model's own actor" in lines[1] and lines[2:] == [None, None]
    text, said = own_actor_note(0.0, 1, "maxutil", None)
    assert "is not this model's own actor (decided after 1 observation)" in text and "maxutil" in text
    assert own_actor_note(0.0, 2, "maxutil", said) == (None, "other")
