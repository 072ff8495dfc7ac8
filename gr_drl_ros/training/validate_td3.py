"""``validate_td3``: check the TD3 implementation on a standard control task against published results.

The task is the classic pendulum swing-up with the dynamics, limits, reward and episode length
of Gymnasium's ``Pendulum-v1`` (g = 10, m = l = 1, dt = 0.05, |torque| <= 2, |theta_dot| <= 8,
200 steps, reward -(theta^2 + 0.1 theta_dot^2 + 0.001 u^2), start theta ~ U(-pi, pi),
theta_dot ~ U(-1, 1)), written here from those equations so no extra dependency is needed.
Reference: the RL Baselines3 Zoo benchmark reports TD3 on Pendulum-v1 at -151.9 +- 90.2 mean
episode return after 20k environment steps (benchmark.md of DLR-RM/rl-baselines3-zoo; 750
evaluation episodes, deterministic policy). This command trains our :class:`gr_drl_ros.core.td3.TD3`
for the same budget and prints both. Not part of CI (a few minutes on 2 cores).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from typing import Optional

import numpy as np

REFERENCE = {"source": "RL Baselines3 Zoo benchmark.md, td3 Pendulum-v1", "mean_return": -151.855,
             "std_return": 90.227, "env_steps": 20_000}


class Pendulum:
    """Pendulum swing-up with Pendulum-v1's equations; actions in [-1, 1] scaled to +-2 N m."""

    max_speed, max_torque, dt, g, m, l, horizon = 8.0, 2.0, 0.05, 10.0, 1.0, 1.0, 200

    def __init__(self, seed: int = 0):
        self.rng = np.random.default_rng(seed)
        self.th = self.thdot = 0.0
        self.t = 0

    def _obs(self) -> np.ndarray:
        return np.array([math.cos(self.th), math.sin(self.th), self.thdot], dtype=np.float32)

    def reset(self) -> np.ndarray:
        self.th = float(self.rng.uniform(-math.pi, math.pi))
        self.thdot = float(self.rng.uniform(-1.0, 1.0))
        self.t = 0
        return self._obs()

    def step(self, a: np.ndarray) -> tuple[np.ndarray, float, bool]:
        u = float(np.clip(a[0], -1.0, 1.0)) * self.max_torque
        th_norm = ((self.th + math.pi) % (2 * math.pi)) - math.pi
        cost = th_norm ** 2 + 0.1 * self.thdot ** 2 + 0.001 * u ** 2
        thdot = self.thdot + (3 * self.g / (2 * self.l) * math.sin(self.th)
                              + 3.0 / (self.m * self.l ** 2) * u) * self.dt
        self.thdot = float(np.clip(thdot, -self.max_speed, self.max_speed))
        self.th = self.th + self.thdot * self.dt
        self.t += 1
        return self._obs(), -cost, self.t >= self.horizon


def run(steps: int = 20_000, start_steps: int = 1_000, eval_episodes: int = 100, seed: int = 0,
        progress: bool = True) -> dict:
    """Train TD3 on the pendulum and evaluate the deterministic policy.

    Returns:
        ``mean_return``, ``std_return`` over ``eval_episodes`` and the wall time.
    """
    import torch

    from gr_drl_ros.core.state import StateSpec
    from gr_drl_ros.core.td3 import TD3, ReplayBuffer, TD3Config

    torch.set_num_threads(1)
    cfg = TD3Config(gamma=0.98, batch_size=128)
    agent = TD3(StateSpec(), cfg, action_dim=1, seed=seed, state_dim=3)
    env, rng = Pendulum(seed), np.random.default_rng(seed)
    buf = ReplayBuffer(3, 1, steps, seed=seed)
    obs = env.reset()
    t0 = time.time()
    it = range(steps)
    if progress:
        from tqdm import tqdm

        it = tqdm(it, desc="pendulum", unit="step", mininterval=2.0)
    for step in it:
        if step < start_steps:
            a = rng.uniform(-1, 1, 1).astype(np.float32)
        else:
            a = np.clip(agent.act(obs) + rng.normal(0, 0.1, 1), -1, 1).astype(np.float32)
        obs2, r, trunc = env.step(a)
        buf.add(obs, a, r, obs2, False)  # time-limit truncation only: never terminal
        obs = env.reset() if trunc else obs2
        if step >= start_steps:
            agent.update(buf.sample(cfg.batch_size))
    returns = []
    ev = Pendulum(seed + 12345)
    for _ in range(eval_episodes):
        o, ret, done = ev.reset(), 0.0, False
        while not done:
            o, r, done = ev.step(agent.act(o))
            ret += r
        returns.append(ret)
    return {"mean_return": float(np.mean(returns)), "std_return": float(np.std(returns)),
            "eval_episodes": eval_episodes, "env_steps": steps, "seed": seed,
            "wall_s": round(time.time() - t0, 1)}


def main(argv: Optional[list[str]] = None) -> int:
    p = argparse.ArgumentParser(prog="validate_td3", description=__doc__.split("\n\n")[0])
    p.add_argument("--steps", type=int, default=REFERENCE["env_steps"])
    p.add_argument("--eval-episodes", type=int, default=100)
    p.add_argument("--seeds", default="0", help="comma-separated seeds")
    p.add_argument("--json", action="store_true")
    a = p.parse_args(argv)
    results = [run(a.steps, eval_episodes=a.eval_episodes, seed=int(s), progress=not a.json)
               for s in a.seeds.split(",")]
    for r in results:
        if a.json:
            print(json.dumps({"task": "pendulum", **r, "reference": REFERENCE}))
        else:
            print(f"seed {r['seed']}: mean return {r['mean_return']:.1f} +- {r['std_return']:.1f} over "
                  f"{r['eval_episodes']} episodes after {r['env_steps']} steps ({r['wall_s']} s)")
    if not a.json:
        print(f"reference ({REFERENCE['source']}): {REFERENCE['mean_return']:.1f} +- "
              f"{REFERENCE['std_return']:.1f} after {REFERENCE['env_steps']} steps")
    return 0


if __name__ == "__main__":
    sys.exit(main())
