"""``benchmark train``: TD3 training throughput: environment steps/s (the default training
worlds, a new family layout every episode, full 180-beam laser, random actions) and gradient
updates/s with the default TrainConfig networks and batch, both single-threaded as training
runs them."""

from __future__ import annotations

import argparse
import json
import time
from typing import Optional

import numpy as np


def measure(seconds: float = 5.0) -> list[dict]:
    import torch

    from gr_drl_ros.core.td3 import ReplayBuffer
    from gr_drl_ros.training.agent import TrainingTD3
    from gr_drl_ros.training.train import TrainConfig, make_env

    torch.set_num_threads(1)
    cfg = TrainConfig()
    world = cfg.worlds[0][0]
    env = make_env(world, 0, cfg)
    rng = np.random.default_rng(0)
    obs, _ = env.reset(seed=0)
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        obs, _, term, trunc, _ = env.step(rng.uniform(-1, 1, 2))
        n += 1
        if term or trunc:
            obs, _ = env.reset()
    env_rate = n / (time.perf_counter() - t0)
    env.close()

    spec = env.state_spec
    agent = TrainingTD3(spec, cfg.td3, seed=0, preact_penalty=cfg.preact_penalty)
    buf = ReplayBuffer(spec.dim, 2, 10_000)
    for _ in range(10_000):
        buf.add(rng.random(spec.dim), rng.uniform(-1, 1, 2), rng.normal(), rng.random(spec.dim), False)
    for _ in range(10):  # warm-up
        agent.update(buf.sample(cfg.td3.batch_size))
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        agent.update(buf.sample(cfg.td3.batch_size))
        n += 1
    upd_rate = n / (time.perf_counter() - t0)
    net = f"{cfg.td3.hidden1}-{cfg.td3.hidden2}, batch {cfg.td3.batch_size}"
    return [{"benchmark": "train_env_steps_per_s", "value": round(env_rate, 1), "world": world},
            {"benchmark": "train_updates_per_s", "value": round(upd_rate, 1), "network": net}]


def main(argv: Optional[list[str]] = None) -> int:
    p = argparse.ArgumentParser(prog="benchmark train", description=__doc__.split("\n\n")[0])
    p.add_argument("--seconds", type=float, default=5.0, help="measuring time per figure")
    p.add_argument("--json", action="store_true")
    a = p.parse_args(argv)
    res = measure(a.seconds)
    for r in res:
        if a.json:
            print(json.dumps(r))
    if not a.json:
        env_r, upd_r = res
        print(f"train: {env_r['value']:.0f} env steps/s (training world family, 180 beams, random actions); "
              f"{upd_r['value']:.0f} TD3 updates/s ({upd_r['network']}); one update per env step "
              f"gives about {1 / (1 / env_r['value'] + 1 / upd_r['value']):.0f} training steps/s per core")
    return 0
