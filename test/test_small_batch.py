"""The node's small-batch numpy passes (gr_drl_ros/core/small_batch.py) against torch."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from gr_drl_ros import paths
from gr_drl_ros.core.measures import score_states
from gr_drl_ros.core.recognizer import Observation, Recognizer, RecognizerConfig
from gr_drl_ros.core.small_batch import SmallBatchNets
from gr_drl_ros.core.state import StateSpec, action_to_cmd, build_state
from gr_drl_ros.core.td3 import TD3, TD3Config, Policy, load_policy


@pytest.fixture(scope="module")
def shipped():
    return load_policy(paths.default_model())


@pytest.fixture(scope="module")
def narrow(tmp_path_factory):
    """A random policy with hidden widths unlike the shipped one's (32, 24)."""
    path = tmp_path_factory.mktemp("model") / "narrow.pt"
    TD3(StateSpec(), TD3Config(hidden1=32, hidden2=24), seed=3).save(path)
    return load_policy(path)


def _states(n: int, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-1, 1, (n, StateSpec().dim)).astype(np.float32)


@pytest.mark.parametrize("which", ["shipped", "narrow"])
@pytest.mark.parametrize("goals", [1, 5, 100])
def test_forward_is_torch_to_float32_rounding(request, which, goals):
    policy = request.getfixturevalue(which)
    nets = SmallBatchNets(policy)
    assert SmallBatchNets.fits(policy)
    s, a = _states(goals), np.array([0.3, -0.7], np.float32)
    q1, q2, mu = nets.forward(s, a, ("q1", "q2", "actor"))
    with torch.inference_mode():
        t1, t2 = policy.critic(torch.from_numpy(s), torch.from_numpy(np.tile(a, (goals, 1))))
        tmu = policy.actor(torch.from_numpy(s))
    np.testing.assert_allclose(q1, t1[:, 0].numpy(), rtol=1e-5, atol=1e-4)
    np.testing.assert_allclose(q2, t2[:, 0].numpy(), rtol=1e-5, atol=1e-4)
    # tanh outputs in [-1, 1]: a few float32 ulps of the 256-term sums of three layers
    np.testing.assert_allclose(mu, tmu.numpy(), rtol=0, atol=1e-5)
    # any subset and order of heads gives the same values, to float32 rounding: BLAS picks its
    # kernel (and its order of summation) by the shape of the stacked weights and by the CPU
    # (AVX2 and AVX-512 machines round differently)
    (only_q2,) = nets.forward(s, a, ("q2",))
    np.testing.assert_allclose(only_q2, q2, rtol=1e-6, atol=1e-6)
    (only_mu,) = nets.forward(s, a, ("actor",))
    np.testing.assert_allclose(only_mu, mu, rtol=0, atol=1e-5)


@pytest.mark.parametrize("measure,head", [("maxutil", "min"), ("maxutil", "q1"), ("likelihood", "q1")])
def test_scores_are_the_measures(shipped, measure, head):
    s, a = _states(7, seed=1), np.array([-0.2, 0.5], np.float32)
    got, mu = SmallBatchNets(shipped).scores(s, a, measure, 0.3, head, actor=True)
    want = score_states(shipped, s, a, measure, 0.3, head)
    assert got.dtype == np.float64 and mu.shape == (7, 2)
    np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-4)
    _, no_mu = SmallBatchNets(shipped).scores(s, a, "maxutil", 0.3, head, actor=False)
    assert no_mu is None
    with pytest.raises(ValueError, match="'advantage' is not one of maxutil, likelihood"):
        SmallBatchNets(shipped).scores(s, a, "advantage", 0.3, head, actor=False)


@pytest.mark.parametrize("head", ["min", "q1"])
def test_maxutil_with_the_advantage_is_q_plus_the_weighted_advantage(shipped, head):
    """``advantage_weight`` k: maxutil's Q plus k (Q1(s, a) - Q1(s, mu(s))), numpy as torch, and
    both equal to the two measures' own scores added; the actor runs whether the check asks or not."""
    s, a = _states(6, seed=4), np.array([0.4, -0.7], np.float32)
    got, mu = SmallBatchNets(shipped).scores(s, a, "maxutil", 0.3, head, actor=False, advantage_weight=2.5)
    want = score_states(shipped, s, a, "maxutil", 0.3, head) + 2.5 * score_states(shipped, s, a, "advantage", 0.3, "q1")
    assert mu.shape == (6, 2)
    np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-4)
    np.testing.assert_allclose(score_states(shipped, s, a, "maxutil", 0.3, head, advantage_weight=2.5), want,
                               rtol=1e-5, atol=1e-4)
    assert np.max(np.abs(got - score_states(shipped, s, a, "maxutil", 0.3, head))) > 0.1  # the term is there


def test_weights_changed_in_place_are_read_again(narrow):
    nets = SmallBatchNets(narrow)
    s, a = _states(3), np.zeros(2, np.float32)
    (before,) = nets.forward(s, a, ("q1",))
    try:
        with torch.no_grad():
            narrow.critic.q1.bias += 5.0
        (after,) = nets.forward(s, a, ("q1",))
        np.testing.assert_allclose(after, before + 5.0, rtol=0, atol=1e-5)
    finally:
        with torch.no_grad():
            narrow.critic.q1.bias -= 5.0


class _OtherCritic(torch.nn.Module):
    """A critic of another layout: Q = the action's first component, for every state."""

    def forward(self, s, a):
        return a[..., :1], a[..., :1]


def test_another_network_layout_goes_through_torch(narrow):
    odd = Policy(narrow.actor, _OtherCritic(), narrow.spec, narrow.cfg, {}, "odd")
    assert not SmallBatchNets.fits(odd)
    assert Recognizer(odd, [[1.0, 0.0], [0.0, 1.0]], RecognizerConfig(measure="likelihood"))._nets is None


def _stream(policy: Policy, n: int, goal, seed: int = 4) -> list[Observation]:
    """Observations whose commands are the policy's actor's for ``goal`` (the own-actor check
    takes the robot for the own actor), with random poses and smooth scans."""
    rng = np.random.default_rng(seed)
    spec, out, prev = policy.spec, [], (0.0, 0.0)
    for k in range(n):
        pose = (float(rng.uniform(-2, 2)), float(rng.uniform(-2, 2)), float(rng.uniform(-math.pi, math.pi)))
        ranges = np.full(spec.beams, rng.uniform(1.0, 6.0))  # smooth: the scan denoiser stays off
        s = build_state(ranges, np.array(pose), np.array(prev), np.asarray(goal, dtype=np.float64), spec)
        cmd = tuple(float(c) for c in action_to_cmd(policy.act(s[None])[0].astype(np.float64), spec))
        out.append(Observation(0.1 * k, pose, ranges, prev, cmd))
        prev = cmd
    return out


@pytest.mark.parametrize("measure,adv", [("maxutil", 0.0), ("maxutil", 2.0), ("likelihood", 2.0)])
def test_recogniser_updates_match_the_torch_path(shipped, measure, adv):
    """Posteriors, running scores and the own-actor probability of a stream, with the small-batch
    passes and with torch's (the recogniser's ``_nets`` removed); ``likelihood`` ignores the
    advantage weight."""
    goals = [[2.0, 1.0], [-1.5, 2.5], [0.5, -3.0], [3.0, -1.0]]
    cfg = RecognizerConfig(measure=measure, own_actor_prior=0.5, advantage_weight=adv)
    fast, slow = Recognizer(shipped, goals, cfg), Recognizer(shipped, goals, cfg)
    assert fast._nets is not None
    slow._nets = None
    for o in _stream(shipped, 30, goals[0]):
        np.testing.assert_allclose(fast.update(o), slow.update(o), rtol=1e-5, atol=1e-7)
        np.testing.assert_allclose(fast.scores, slow.scores, rtol=1e-5, atol=1e-3)
        assert fast.own_actor_probability == pytest.approx(slow.own_actor_probability, rel=1e-5, abs=1e-9)
    assert fast.own_actor_probability > 0.99  # taken for the own actor: the actor ran at every update


@pytest.mark.parametrize("measure, own, adv", [("maxutil", 0.5, 0.0), ("maxutil", 0.0, 0.0), ("likelihood", 0.5, 0.0),
                                               ("maxutil", 0.0, 1.5)])
def test_an_update_prepared_ahead_is_the_update_to_the_bit(shipped, measure, own, adv):
    """``Recognizer.prepare`` with a step's pose, scan and previous command (before its
    command is known), then ``update``: the same posteriors, scores and own-actor probability to
    the bit as without; a preparation for another state, or one made before ``configure``, is
    not used."""
    goals = [[2.0, 1.0], [-1.5, 2.5], [0.5, -3.0], [3.0, -1.0]]
    cfg = RecognizerConfig(measure=measure, own_actor_prior=own, advantage_weight=adv)
    ahead, plain = Recognizer(shipped, goals, cfg), Recognizer(shipped, goals, cfg)
    stream = _stream(shipped, 30, goals[1])
    for k, o in enumerate(stream):
        if k % 5 == 3:  # prepared for a pose this step does not have
            assert ahead.prepare((o.pose[0] + 0.1, o.pose[1], o.pose[2]), o.ranges, o.prev_cmd)
        elif k % 5 != 4:
            assert ahead.prepare(o.pose, o.ranges, o.prev_cmd)
        np.testing.assert_array_equal(ahead.update(o), plain.update(o))
        np.testing.assert_array_equal(ahead.scores, plain.scores)
        assert ahead.own_actor_probability == plain.own_actor_probability
    assert ahead.prepared_updates == 18  # 3 of every 5 steps
    o = stream[0]
    assert ahead.prepare(o.pose, o.ranges, o.prev_cmd)
    ahead.configure(RecognizerConfig(measure=measure, own_actor_prior=own, temperature=3.0, advantage_weight=adv))
    ahead.update(o)
    assert ahead.prepared_updates == 18
    # measures the small-batch passes do not run, and observations that cannot be scored, are not prepared
    assert not Recognizer(shipped, goals, RecognizerConfig(measure="advantage")).prepare(o.pose, o.ranges, o.prev_cmd)
    assert not ahead.prepare((math.nan, 0.0, 0.0), o.ranges, o.prev_cmd)
    assert not ahead.prepare(o.pose, o.ranges[:-1], o.prev_cmd)
