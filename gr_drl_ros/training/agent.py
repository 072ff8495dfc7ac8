"""The TD3 agent as training runs it: :class:`gr_drl_ros.core.td3.TD3` with a penalty on the
actor's pre-tanh activations.

Why: the actor's tanh output saturates. In the runs that collapsed into standing still and
turning at full rate (docs in ``models/README.md``), the actor's pre-activations had reached
about -15 for both outputs within a few thousand updates (v = 0, omega = -omega_max): there
tanh's slope is about 1e-13, the actor's gradient is exactly zero, and no later change of the
critic can move it, while the clipped exploration noise keeps the new data at that corner.
A small quadratic penalty on the pre-activations keeps them in the range where tanh still
has a slope (|u| of a few units: the extreme commands stay reachable, tanh(3) = 0.995) and,
where the critic is flat in the action, pulls the actor back towards moderate commands. The
networks, the update and the checkpoint are otherwise those of the core TD3.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

from gr_drl_ros.core.state import StateSpec
from gr_drl_ros.core.td3 import TD3, TD3Config


class TrainingTD3(TD3):
    """TD3 whose actor loss adds ``preact_penalty * mean(u^2)`` for the pre-tanh output u.

    Args:
        spec, cfg, seed: as :class:`~gr_drl_ros.core.td3.TD3`.
        preact_penalty: weight of the penalty (0 gives plain TD3).
    """

    def __init__(self, spec: StateSpec, cfg: TD3Config = TD3Config(), seed: int = 0,
                 preact_penalty: float = 0.0):
        if preact_penalty < 0:
            raise ValueError(f"preact_penalty must be >= 0, got {preact_penalty}")
        super().__init__(spec, cfg, seed=seed)
        self.preact_penalty = preact_penalty

    def preactivation(self, s: torch.Tensor) -> torch.Tensor:
        """The actor's output before tanh."""
        a = self.actor
        return a.l3(F.relu(a.l2(F.relu(a.l1(s)))))

    def actor_loss(self, s: torch.Tensor) -> tuple[torch.Tensor, dict]:
        """-Q1(s, tanh(u)) plus the penalty on the pre-tanh outputs u; reports mean |u|
        (``preact_abs``)."""
        u = self.preactivation(s)
        loss = -self.critic(s, torch.tanh(u))[0].mean() + self.preact_penalty * (u * u).mean()
        return loss, {"preact_abs": u.detach().abs().mean().item()}
