"""The networks' forward passes for the node's small batches, in float32 numpy.

One live update scores a handful of goal-relative states (one row per candidate goal). At
that size what costs is not the arithmetic but the calls: through torch, the default
``maxutil`` (both critic heads) and the own-actor check's actor pass take about a dozen module
calls and two trips through :func:`gr_drl_ros.core.measures.score_states`. Here the first
layers of every network needed are one stacked matrix product, the second layers one batched
product, then the output layers. ``benchmark recognizer`` prints the update times of both
paths side by side.

The values are the torch path's to float32 rounding (``test/test_small_batch.py`` compares
them); the offline path stays in torch, where rows are many and bfloat16 is an option.
Weights are read from the policy's modules and read again whenever one of them changes in
place (a parameter's version counter moves), as :func:`gr_drl_ros.core.measures._bf16` does.
"""

from __future__ import annotations

from typing import Optional

import numpy as np

from gr_drl_ros.core.td3 import Actor, Critic, Policy

#: the measures this path computes (others go through torch)
MEASURES = ("maxutil", "likelihood")


def _np(t) -> np.ndarray:
    return t.detach().cpu().numpy().astype(np.float32)


def _c(a: np.ndarray) -> np.ndarray:
    """C order: BLAS is slower on a transposed (Fortran-order) weight at this size."""
    return np.ascontiguousarray(a)


class SmallBatchNets:
    """The actor and twin critic of a :class:`gr_drl_ros.core.td3.Policy` as numpy passes."""

    def __init__(self, policy: Policy):
        self.policy = policy
        self._params = [*policy.actor.parameters(), *policy.critic.parameters()]
        self._version: Optional[tuple] = None
        self._stacks: dict = {}

    @staticmethod
    def fits(policy: Policy) -> bool:
        """Whether ``policy`` has this package's network layout (the classes of
        :mod:`gr_drl_ros.core.td3`, both networks' hidden layers of equal widths)."""
        a, c = policy.actor, policy.critic
        return (type(a) is Actor and type(c) is Critic and a.l1.out_features == c.s1.out_features
                and a.l2.out_features == c.c1.out_features)

    def _stack(self, heads: tuple) -> tuple:
        """Stacked weights for ``heads`` (a tuple of ``q1``, ``q2``, ``actor``, critics first)."""
        version = tuple(p._version for p in self._params)
        if version != self._version:
            self._version, self._stacks = version, {}
        hit = self._stacks.get(heads)
        if hit is None:
            a, c = self.policy.actor, self.policy.critic
            layers = {"q1": (c.s1, c.c1, c.q1), "q2": (c.s2, c.c2, c.q2), "actor": (a.l1, a.l2, a.l3)}
            first = [layers[h][0] for h in heads]
            second = [layers[h][1] for h in heads]
            h1 = first[0].out_features
            w1 = _c(np.concatenate([_np(l.weight).T for l in first], 1))
            b1 = np.concatenate([_np(l.bias) for l in first])
            w2 = _c(np.stack([_np(l.weight)[:, :h1].T for l in second]))  # (k, H1, H2)
            b2 = np.stack([_np(l.bias) for l in second])[:, None, :]
            w_act = _c(np.stack([_np(l.weight)[:, h1:].T for l, h in zip(second, heads) if h != "actor"])) \
                if "q1" in heads or "q2" in heads else np.zeros((0, 2, w2.shape[-1]), np.float32)
            outs = [(_c(_np(layers[h][2].weight).T), _np(layers[h][2].bias)) for h in heads]
            hit = (h1, w1, b1, w2, b2, w_act, outs)
            self._stacks[heads] = hit
        return hit

    def version(self) -> tuple:
        """The weights' version (parameter version counters): a state pass of another
        version is stale."""
        return tuple(p._version for p in self._params)

    @staticmethod
    def heads(measure: str, head: str, actor: bool, advantage: bool = False) -> tuple:
        """The networks :meth:`scores` runs for ``measure`` with the critic ``head`` (``q1`` or
        ``min``, resolved) and, with ``actor``, the own-actor check's actor; ``advantage``:
        ``maxutil`` with an advantage weight, which needs the actor too."""
        if measure not in MEASURES:
            raise ValueError(f"measure '{measure}' is not one of {', '.join(MEASURES)} (the small-batch path)")
        critics = () if measure == "likelihood" else ("q1", "q2") if head == "min" else ("q1",)
        return critics + (("actor",) if actor or advantage or measure == "likelihood" else ())

    def state_pass(self, states: np.ndarray, heads: tuple) -> np.ndarray:
        """The part of :meth:`forward` that the action does not enter: each head's second layer
        before the action and the ReLU, (len(heads), G, H2), for (G, dim) states."""
        h1, w1, b1, w2, b2, _, _ = self._stack(heads)
        s = np.asarray(states, dtype=np.float32)
        h = s @ w1
        h += b1
        np.maximum(h, 0.0, out=h)
        z = np.matmul(h.reshape(len(s), len(heads), h1).transpose(1, 0, 2), w2)
        z += b2
        return z

    def finish(self, z: np.ndarray, action: np.ndarray, heads: tuple) -> list[np.ndarray]:
        """The rest of :meth:`forward` from a :meth:`state_pass` (left as it is): the action,
        the ReLU and the output layers."""
        _, _, _, _, _, w_act, outs = self._stack(heads)
        z = z.copy()
        critics = len(w_act)
        if critics:
            z[:critics] += (np.asarray(action, dtype=np.float32) @ w_act)[:, None, :]
        np.maximum(z, 0.0, out=z)
        res = []
        for k, (w, b) in enumerate(outs):
            y = z[k] @ w + b
            res.append(y[:, 0] if k < critics else np.tanh(y))
        return res

    def forward(self, states: np.ndarray, action: np.ndarray, heads: tuple) -> list[np.ndarray]:
        """For (G, dim) states and one action (2,) taken in all of them: Q of each critic head
        in ``heads`` at that action (G,) and, for ``actor``, mu(s) (G, 2), in ``heads``' order."""
        return self.finish(self.state_pass(states, heads), action, heads)

    def scores(self, states: np.ndarray, action: np.ndarray, measure: str, sigma: float, head: str,
               actor: bool, z: Optional[np.ndarray] = None,
               advantage_weight: float = 0.0) -> tuple[np.ndarray, Optional[np.ndarray]]:
        """(the ``measure``'s scores (G,) float64, mu(s) (G, 2) or None): ``maxutil`` with the
        critic ``head`` (``q1`` or ``min``, resolved), plus ``advantage_weight`` times Q1(s, a) -
        Q1(s, mu(s)), or ``likelihood`` at ``sigma``; mu is computed in the same pass when
        ``actor`` (the own-actor check) or the measure needs it. ``z``: the :meth:`state_pass`
        of ``states`` for these heads, done ahead."""
        heads = self.heads(measure, head, actor, advantage_weight > 0.0)
        if z is None:
            z = self.state_pass(states, heads)
        out = self.finish(z, action, heads)
        want_mu = heads[-1] == "actor"
        mu = out[-1] if want_mu else None
        if measure == "likelihood":
            return likelihood_scores(action, mu, sigma), mu
        q = out[0] if heads[1:2] != ("q2",) else np.minimum(out[0], out[1])
        if advantage_weight > 0.0:
            _, _, _, _, _, w_act, outs = self._stack(heads)
            pre = z[0] + mu.astype(np.float32) @ w_act[0]  # Q1's combined layer at mu(s), row by row
            np.maximum(pre, 0.0, out=pre)
            q1_mu = (pre @ outs[0][0] + outs[0][1])[:, 0]
            return q.astype(np.float64) + advantage_weight * (out[0].astype(np.float64) - q1_mu.astype(np.float64)), mu
        return q.astype(np.float64), mu


def likelihood_scores(action: np.ndarray, mu: np.ndarray, sigma: float) -> np.ndarray:
    """-|a - mu|^2 / (2 sigma^2) per row, float64 (the ``likelihood`` measure)."""
    d = np.asarray(action, dtype=np.float64) - np.asarray(mu, dtype=np.float64)
    return -(d * d).sum(-1) / (2.0 * sigma * sigma)
