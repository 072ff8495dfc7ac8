"""``python -m gr_drl_ros.training.diagnose MODEL``: look inside a policy for the
stand-still-and-spin collapse.

Drives the deterministic actor for a few seeded episodes of the training world family's
validation layouts and prints, over the states it visits: the actor's pre-tanh activations
(mean and largest magnitude per output), its mean command, the gradient the actor would get
through tanh (dQ/du = dQ/da (1 - tanh(u)^2)), and the critic's spread across a 5 x 5 grid of
actions at a few of those states. A collapsed actor shows pre-activations of ten or more
units, a mean command of v = 0 and |omega| = omega_max, and a gradient of exactly zero.
"""

from __future__ import annotations

import argparse
import sys
from typing import Optional

import numpy as np


def diagnose(model: str, episodes: int = 4, steps: int = 60) -> dict:
    """The figures printed by the command, as a dict."""
    import torch

    from gr_drl_ros.core.td3 import load_policy
    from gr_drl_ros.training.nav_env import NavEnv
    from sim_bridge.world_family import validation_worlds

    torch.set_num_threads(1)
    pol = load_policy(model)
    worlds = validation_worlds(episodes)
    env = NavEnv(worlds[0], seed=0)
    states = []
    try:
        for ep, w in enumerate(worlds):
            env.set_world(w)
            obs, _ = env.reset(seed=ep, moving_count=0)
            for _ in range(steps):
                states.append(obs)
                obs, _, term, trunc, _ = env.step(pol.act(obs))
                if term or trunc:
                    break
    finally:
        env.close()
    s = torch.as_tensor(np.array(states))
    a = pol.actor
    with torch.no_grad():
        u = a.l3(torch.relu(a.l2(torch.relu(a.l1(s)))))
    act = torch.tanh(u).requires_grad_(True)
    pol.critic.requires_grad_(False)
    pol.critic(s, act)[0].sum().backward()
    grad_u = (act.grad * (1 - act.detach() ** 2)).abs().mean(0)
    grid = torch.tensor([[x, y] for x in np.linspace(-1, 1, 5) for y in np.linspace(-1, 1, 5)], dtype=torch.float32)
    spreads = []
    with torch.no_grad():
        for i in np.linspace(0, len(s) - 1, min(4, len(s))).astype(int):
            q = pol.critic.q_min(s[i].expand(len(grid), -1), grid)
            spreads.append((float(q.mean()), float(q.max() - q.min())))
    cmd = torch.tanh(u).mean(0).numpy()
    return {"states": len(states), "preact_mean": u.mean(0).tolist(), "preact_absmax": u.abs().max(0).values.tolist(),
            "v_mean": float(pol.spec.v_max * (cmd[0] + 1) / 2), "omega_mean": float(pol.spec.omega_max * cmd[1]),
            "actor_grad_through_tanh": grad_u.tolist(), "q_mean_and_spread_over_actions": spreads}


def main(argv: Optional[list[str]] = None) -> int:
    p = argparse.ArgumentParser(prog="python -m gr_drl_ros.training.diagnose", description=__doc__.split("\n\n")[0])
    p.add_argument("model")
    p.add_argument("--episodes", type=int, default=4)
    a = p.parse_args(argv)
    from gr_drl_ros.core.td3 import ModelLoadError

    try:
        d = diagnose(a.model, a.episodes)
    except ModelLoadError as e:
        print(f"diagnose: error: {e}", file=sys.stderr)
        return 2
    print(f"{a.model}: {d['states']} states on validation layouts")
    print(f"  actor pre-tanh u: mean {np.round(d['preact_mean'], 2).tolist()}, "
          f"max |u| {np.round(d['preact_absmax'], 2).tolist()} (v, omega)")
    print(f"  mean command: v {d['v_mean']:.3f} m/s, omega {d['omega_mean']:.3f} rad/s")
    print(f"  mean |dQ/du| through tanh: {np.round(d['actor_grad_through_tanh'], 6).tolist()}")
    for m, sp in d["q_mean_and_spread_over_actions"]:
        print(f"  a state: Q mean {m:.2f}, spread over a 5x5 action grid {sp:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
