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
from gr_drl_ros.core.td3 import TD3, TD3Config, polyak_update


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

    def update(self, batch: tuple[torch.Tensor, ...]) -> dict:
        """One TD3 iteration (as the core's) with the penalised actor loss.

        Returns:
            ``critic_loss``; on actor steps also ``actor_loss`` and ``preact_abs`` (mean |u|).
        """
        c = self.cfg
        s, a, r, s2, not_done = batch
        with torch.no_grad():
            noise = (torch.randn(a.shape, generator=self._gen) * c.policy_noise).clamp(-c.noise_clip, c.noise_clip)
            a2 = (self.actor_target(s2) + noise).clamp(-1.0, 1.0)
            tq1, tq2 = self.critic_target(s2, a2)
            target = r + not_done * c.gamma * torch.minimum(tq1, tq2)
        q1, q2 = self.critic(s, a)
        critic_loss = F.mse_loss(q1, target) + F.mse_loss(q2, target)
        self.critic_opt.zero_grad(set_to_none=True)
        critic_loss.backward()
        self.critic_opt.step()
        self.updates += 1
        out = {"critic_loss": critic_loss.item()}
        if self.updates % c.policy_delay == 0:
            u = self.preactivation(s)
            actor_loss = -self.critic(s, torch.tanh(u))[0].mean() + self.preact_penalty * (u * u).mean()
            self.actor_opt.zero_grad(set_to_none=True)
            actor_loss.backward()
            self.actor_opt.step()
            polyak_update(self.actor, self.actor_target, c.tau)
            polyak_update(self.critic, self.critic_target, c.tau)
            out["actor_loss"] = actor_loss.item()
            out["preact_abs"] = u.detach().abs().mean().item()
        return out
