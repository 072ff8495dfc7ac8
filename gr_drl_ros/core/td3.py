"""TD3 (Fujimoto et al. 2018) with the network shapes of GR_DRL (Fang et al. 2023, section 4).

- Actor: two fully connected ReLU layers, tanh output a in [-1, 1]^2.
- Critic (twin): the state passes a layer of its own, L_s = ReLU(FC(s)); the combined layer
  L_c = ReLU(Linear(cat[L_s, a])) mixes it with the action (the paper's
  L_s W_tau1 + a W_tau2 + b_tau2, trainable here: the public code the paper follows builds
  it from ``.weight.data`` and so never trains it); then a linear Q head.
- Clipped double-Q targets, target policy smoothing, delayed actor and target updates.

Checkpoints are plain state dicts plus the config and the state spec, loaded with
``torch.load(weights_only=True)`` so an untrusted file cannot run code. No rclpy.
"""

from __future__ import annotations

import copy
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Optional

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

from gr_drl_ros.core.state import StateSpec

CHECKPOINT_FORMAT = "gr_drl_ros.td3/1"  # a file-format name, kept across module moves


@dataclass(frozen=True)
class TD3Config:
    """Hyper-parameters of TD3."""

    hidden1: int = 256  #: width of the first hidden layer (actor and critic state layer)
    hidden2: int = 256  #: width of the second hidden layer (actor) / combined layer (critic)
    gamma: float = 0.99  #: discount
    tau: float = 0.005  #: Polyak factor of the target networks
    lr_actor: float = 3e-4
    lr_critic: float = 3e-4
    policy_noise: float = 0.2  #: std of the target policy smoothing noise (actor units)
    noise_clip: float = 0.5  #: clip of the smoothing noise
    policy_delay: int = 2  #: critic updates per actor (and target) update
    batch_size: int = 256

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "TD3Config":
        return cls(**{k: d[k] for k in cls.__dataclass_fields__ if k in d})


class Actor(nn.Module):
    """mu(s): two FC+ReLU layers and a tanh output."""

    def __init__(self, state_dim: int, action_dim: int, h1: int, h2: int):
        super().__init__()
        self.l1 = nn.Linear(state_dim, h1)
        self.l2 = nn.Linear(h1, h2)
        self.l3 = nn.Linear(h2, action_dim)

    def forward(self, s: torch.Tensor) -> torch.Tensor:
        return torch.tanh(self.l3(F.relu(self.l2(F.relu(self.l1(s))))))


class Critic(nn.Module):
    """Twin Q heads, each L_s = ReLU(FC(s)), L_c = ReLU(Linear([L_s, a])), Q = Linear(L_c)."""

    def __init__(self, state_dim: int, action_dim: int, h1: int, h2: int):
        super().__init__()
        self.s1, self.c1, self.q1 = nn.Linear(state_dim, h1), nn.Linear(h1 + action_dim, h2), nn.Linear(h2, 1)
        self.s2, self.c2, self.q2 = nn.Linear(state_dim, h1), nn.Linear(h1 + action_dim, h2), nn.Linear(h2, 1)

    def forward(self, s: torch.Tensor, a: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Both heads, each of shape (..., 1)."""
        l1 = F.relu(self.c1(torch.cat([F.relu(self.s1(s)), a], -1)))
        l2 = F.relu(self.c2(torch.cat([F.relu(self.s2(s)), a], -1)))
        return self.q1(l1), self.q2(l2)

    def q_min(self, s: torch.Tensor, a: torch.Tensor) -> torch.Tensor:
        """min(Q1, Q2): the clipped double-Q value, shape (...)."""
        q1, q2 = self(s, a)
        return torch.minimum(q1, q2).squeeze(-1)


def polyak_update(net: nn.Module, target: nn.Module, tau: float) -> None:
    """target <- tau * net + (1 - tau) * target."""
    with torch.no_grad():
        for p, tp in zip(net.parameters(), target.parameters()):
            tp.mul_(1.0 - tau).add_(p, alpha=tau)


class ReplayBuffer:
    """A fixed-size ring buffer of (s, a, r, s', not_done) in float32 numpy arrays."""

    def __init__(self, state_dim: int, action_dim: int, capacity: int, seed: int = 0):
        self.capacity, self.ptr, self.size = capacity, 0, 0
        self.s = np.zeros((capacity, state_dim), np.float32)
        self.a = np.zeros((capacity, action_dim), np.float32)
        self.r = np.zeros((capacity, 1), np.float32)
        self.s2 = np.zeros((capacity, state_dim), np.float32)
        self.not_done = np.zeros((capacity, 1), np.float32)
        self.rng = np.random.default_rng(seed)

    def add(self, s, a, r, s2, terminal: bool) -> None:
        i = self.ptr
        self.s[i], self.a[i], self.r[i], self.s2[i] = s, a, r, s2
        self.not_done[i] = 0.0 if terminal else 1.0
        self.ptr = (i + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)

    def sample(self, n: int) -> tuple[torch.Tensor, ...]:
        idx = self.rng.integers(0, self.size, n)
        return tuple(torch.from_numpy(x[idx]) for x in (self.s, self.a, self.r, self.s2, self.not_done))


@torch.no_grad()
def smoothed_target(actor: nn.Module, critic: nn.Module, r: torch.Tensor, s2: torch.Tensor, not_done: torch.Tensor,
                    gamma: float, policy_noise: float, noise_clip: float, gen: torch.Generator) -> torch.Tensor:
    """TD3's target: r + gamma min(Q1', Q2')(s', actor(s') + clipped noise), zero past a terminal."""
    a2 = actor(s2)
    noise = (torch.randn(a2.shape, generator=gen) * policy_noise).clamp(-noise_clip, noise_clip)
    return r + not_done * gamma * torch.minimum(*critic(s2, (a2 + noise).clamp(-1.0, 1.0)))


class TD3:
    """The agent: actor, twin critic, their targets and optimisers."""

    def __init__(self, spec: StateSpec, cfg: TD3Config = TD3Config(), action_dim: int = 2, seed: int = 0,
                 state_dim: Optional[int] = None):
        """Args:
            spec: the navigation state spec (stored in checkpoints; sets the state size).
            cfg: hyper-parameters.
            action_dim: action size.
            seed: seeds the network initialisation and the smoothing noise.
            state_dim: overrides ``spec.dim`` (for other tasks, e.g. the Pendulum validation).
        """
        torch.manual_seed(seed)
        self.spec, self.cfg, self.action_dim = spec, cfg, action_dim
        sdim = spec.dim if state_dim is None else state_dim
        self.actor = Actor(sdim, action_dim, cfg.hidden1, cfg.hidden2)
        self.critic = Critic(sdim, action_dim, cfg.hidden1, cfg.hidden2)
        self.actor_target = copy.deepcopy(self.actor).requires_grad_(False)
        self.critic_target = copy.deepcopy(self.critic).requires_grad_(False)
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=cfg.lr_actor)
        self.critic_opt = torch.optim.Adam(self.critic.parameters(), lr=cfg.lr_critic)
        self.updates = 0
        self._gen = torch.Generator().manual_seed(seed)

    @torch.no_grad()
    def act(self, state: np.ndarray) -> np.ndarray:
        """Deterministic action mu(s) for one state or a batch."""
        return self.actor(torch.as_tensor(state, dtype=torch.float32)).numpy()

    def actor_loss(self, s: torch.Tensor) -> tuple[torch.Tensor, dict]:
        """The actor's objective on a batch of states, -Q1(s, mu(s)), and figures to report
        with it (none here; a trainer may add a regulariser and its figures)."""
        return -self.critic(s, self.actor(s))[0].mean(), {}

    def update(self, batch: tuple[torch.Tensor, ...]) -> dict:
        """One TD3 iteration: a critic step, and every ``policy_delay`` an actor step and
        a Polyak update of both targets.

        Returns:
            ``critic_loss`` and, on actor steps, ``actor_loss``.
        """
        c = self.cfg
        s, a, r, s2, not_done = batch
        with torch.no_grad():
            target = smoothed_target(self.actor_target, self.critic_target, r, s2, not_done, c.gamma,
                                     c.policy_noise, c.noise_clip, self._gen)
        q1, q2 = self.critic(s, a)
        critic_loss = F.mse_loss(q1, target) + F.mse_loss(q2, target)
        self.critic_opt.zero_grad(set_to_none=True)
        critic_loss.backward()
        self.critic_opt.step()
        self.updates += 1
        out = {"critic_loss": critic_loss.item()}
        if self.updates % c.policy_delay == 0:
            actor_loss, extra = self.actor_loss(s)
            self.actor_opt.zero_grad(set_to_none=True)
            actor_loss.backward()
            self.actor_opt.step()
            polyak_update(self.actor, self.actor_target, c.tau)
            polyak_update(self.critic, self.critic_target, c.tau)
            out["actor_loss"] = actor_loss.item()
            out.update(extra)
        return out

    # ---- checkpoints ----------------------------------------------------------------------

    def checkpoint(self, extra: Optional[dict] = None) -> dict:
        return {"format": CHECKPOINT_FORMAT, "td3": self.cfg.to_dict(), "state_spec": self.spec.to_dict(),
                "action_dim": self.action_dim, "actor": self.actor.state_dict(),
                "critic": self.critic.state_dict(), "extra": extra or {}}

    def save(self, path: str | Path, extra: Optional[dict] = None) -> None:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(path.suffix + ".tmp")
        torch.save(self.checkpoint(extra), tmp)
        tmp.replace(path)


class ModelLoadError(RuntimeError):
    """A model file is missing, corrupt or not a GR_DRL checkpoint; the message says which."""


@dataclass
class Policy:
    """A loaded, frozen model: the actor and critic for inference, plus their metadata."""

    actor: Actor
    critic: Critic
    spec: StateSpec
    cfg: TD3Config
    extra: dict
    path: str

    @torch.no_grad()
    def act(self, states: np.ndarray) -> np.ndarray:
        return self.actor(torch.as_tensor(states, dtype=torch.float32)).numpy()


#: The largest layer width and action size a checkpoint may declare: far above any model of this
#: package, low enough that a forged config cannot make the loader allocate gigabytes.
MAX_HIDDEN = 8192
MAX_ACTION_DIM = 16


def _check_sizes(cfg: TD3Config, action_dim: int) -> None:
    for name, v, hi in (("td3.hidden1", cfg.hidden1, MAX_HIDDEN), ("td3.hidden2", cfg.hidden2, MAX_HIDDEN),
                        ("action_dim", action_dim, MAX_ACTION_DIM)):
        if isinstance(v, bool) or not isinstance(v, int) or not 1 <= v <= hi:
            raise ValueError(f"{name} = {v!r} must be an integer in [1, {hi}]")


def _check_weights(state: object, net: str) -> None:
    """Refuse a state dict whose entries are not finite floating-point tensors, naming the tensor.

    A NaN or infinite weight would turn every Q value and every posterior into NaN, silently.
    """
    if not isinstance(state, dict):
        raise TypeError(f"'{net}' is a {type(state).__name__}, not a state dict")
    for key, t in state.items():
        if not isinstance(t, torch.Tensor):
            raise TypeError(f"tensor {net}.{key} is a {type(t).__name__}, not a tensor")
        if not t.is_floating_point():
            raise TypeError(f"tensor {net}.{key} has dtype {t.dtype}, not floating point")
        bad = ~torch.isfinite(t)
        if bool(bad.any()):
            first = t[bad].flatten()[0].item()
            raise ValueError(f"tensor {net}.{key} has {int(bad.sum())} non-finite of {t.numel()} "
                             f"entries (first: {first})")


def load_policy(path: str | Path) -> Policy:
    """Load a checkpoint for inference.

    Raises:
        ModelLoadError: missing file, unreadable or non-checkpoint content, weights that
            do not match the stored config, or a weight that is not finite (NaN, inf); the
            message names the file, the tensor and the problem.
    """
    path = Path(path)
    if not path.is_file():
        raise ModelLoadError(f"model file not found: {path}")
    try:
        ck = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # torch raises many types for bad files; report them all plainly
        raise ModelLoadError(f"model file {path} is not a readable checkpoint ({type(e).__name__}: "
                             f"{str(e).splitlines()[0] if str(e) else 'no detail'})") from None
    if not isinstance(ck, dict) or ck.get("format") != CHECKPOINT_FORMAT:
        fmt = ck.get("format") if isinstance(ck, dict) else type(ck).__name__
        raise ModelLoadError(f"model file {path} is not a {CHECKPOINT_FORMAT} checkpoint (format: {fmt!r})")
    try:
        spec = StateSpec.from_dict(ck["state_spec"])
        cfg = TD3Config.from_dict(ck["td3"])
        adim = int(ck["action_dim"])
        _check_sizes(cfg, adim)
        for net in ("actor", "critic"):
            _check_weights(ck[net], net)
        actor = Actor(spec.dim, adim, cfg.hidden1, cfg.hidden2)
        critic = Critic(spec.dim, adim, cfg.hidden1, cfg.hidden2)
        actor.load_state_dict(ck["actor"])
        critic.load_state_dict(ck["critic"])
        extra = dict(ck.get("extra") or {})
    except (KeyError, TypeError, ValueError, RuntimeError) as e:
        detail = str(e).splitlines()[0] if str(e) else "no detail"
        raise ModelLoadError(f"model file {path} is not a usable checkpoint ({type(e).__name__}: {detail})") from None
    actor.eval().requires_grad_(False)
    critic.eval().requires_grad_(False)
    return Policy(actor, critic, spec, cfg, extra, str(path))
