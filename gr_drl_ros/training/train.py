"""Training of the goal-conditioned TD3 navigation policy: a config, a run you can call from a
test with tiny numbers, and the ``train_td3`` command line.

A run trains on a mix of worlds through :class:`gr_drl_ros.training.nav_env.NavEnv`, evaluates the
deterministic policy every ``eval_every`` steps on a fixed set of seeded episodes, keeps the
checkpoint with the best evaluation success (ties broken by fewer collisions), and writes a
CSV log and a learning-curve PNG next to it. Several seeds can run in parallel processes;
the best of them is copied to ``--out``. No rclpy.
"""

from __future__ import annotations

import argparse
import csv
import json
import logging
import multiprocessing as mp
import os
import shutil
import sys
import time
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Callable, Optional

import numpy as np
import yaml

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class TrainConfig:
    """One training run. Every field can be set from YAML or a ``--field value`` flag."""

    seed: int = 0  #: seeds torch, the replay buffer, exploration and the worlds
    total_steps: int = 120_000  #: environment steps
    start_steps: int = 10_000  #: warm-up steps before the policy acts (see ``guided_fraction``)
    #: fraction of warm-up episodes driven by a noisy go-to-goal heading controller instead
    #: of uniform random actions: off-policy transitions that reach goals, so the critic sees
    #: the goal reward early (uniform random driving almost never reaches a goal 1-8 m away,
    #: and runs then settle on standing still and spinning, the known failure of this task)
    guided_fraction: float = 0.5
    updates_per_step: float = 1.0  #: gradient updates per environment step
    expl_noise: float = 0.2  #: std of the Gaussian exploration noise (actor units)
    max_episode_steps: int = 300  #: truncation cap (not terminal)
    buffer_size: int = 1_000_000
    eval_every: int = 10_000  #: steps between evaluations
    eval_episodes: int = 40  #: fixed seeded episodes per evaluation, split over eval worlds
    #: training worlds and the fraction of episodes drawn in each
    worlds: tuple = (("train", 0.75), ("test_map_dynamic", 0.25))
    eval_worlds: tuple = ("train", "test_map_dynamic")
    hidden1: int = 256
    hidden2: int = 256
    batch_size: int = 128
    gamma: float = 0.99
    tau: float = 0.005
    lr_actor: float = 3e-4
    lr_critic: float = 3e-4
    policy_noise: float = 0.2
    noise_clip: float = 0.5
    policy_delay: int = 2
    threads: int = 1  #: torch intra-op threads per run

    def td3(self):
        from gr_drl_ros.core.td3 import TD3Config

        return TD3Config(hidden1=self.hidden1, hidden2=self.hidden2, gamma=self.gamma, tau=self.tau,
                         lr_actor=self.lr_actor, lr_critic=self.lr_critic, policy_noise=self.policy_noise,
                         noise_clip=self.noise_clip, policy_delay=self.policy_delay,
                         batch_size=self.batch_size)


def config_from_dict(d: dict, base: TrainConfig = TrainConfig()) -> TrainConfig:
    """Overlay a mapping on a config, rejecting unknown keys by name."""
    names = {f.name for f in fields(TrainConfig)}
    bad = sorted(set(d) - names)
    if bad:
        raise ValueError(f"unknown training config field '{bad[0]}' (known: {sorted(names)})")
    d = dict(d)
    if "worlds" in d:
        d["worlds"] = tuple((str(w), float(p)) for w, p in
                            (d["worlds"].items() if isinstance(d["worlds"], dict) else d["worlds"]))
    if "eval_worlds" in d:
        d["eval_worlds"] = tuple(d["eval_worlds"])
    return replace(base, **d)


def evaluate_policy(act: Callable[[np.ndarray], np.ndarray], world: str, episodes: int, seed0: int,
                    max_steps: int = 300, moving: Optional[int] = None) -> dict:
    """Run the deterministic policy on seeded episodes of one world.

    Returns:
        counts and rates of ``goal``, ``collision``, ``timeout`` and mean steps to the goal.
    """
    from gr_drl_ros.training.nav_env import NavEnv
    from sim_bridge.world_config import load_world

    env = NavEnv(load_world(world), seed=seed0, max_steps=max_steps)
    counts = {"goal": 0, "collision": 0, "timeout": 0}
    steps_to_goal = []
    for ep in range(episodes):
        obs, _ = env.reset(seed=seed0 + ep, moving_count=moving)
        while True:
            obs, _, term, trunc, info = env.step(act(obs))
            if term or trunc:
                break
        counts[info["event"]] += 1
        if info["event"] == "goal":
            steps_to_goal.append(env.stats.steps)
    env.close()
    n = max(episodes, 1)
    return {"world": world, "episodes": episodes, **counts,
            "success": counts["goal"] / n, "collision_rate": counts["collision"] / n,
            "timeout_rate": counts["timeout"] / n,
            "mean_steps_to_goal": float(np.mean(steps_to_goal)) if steps_to_goal else None}


EVAL_SEED0 = 1_000  #: evaluation during training uses seeds 1000.. (held-out tests use 100000..)


def train(cfg: TrainConfig, out_dir: str | Path, progress: bool = True) -> dict:
    """Train one seed; write ``best.pt``, ``last.pt``, ``log.csv``, ``curve.png``, ``summary.json``.

    Returns:
        The summary (best evaluation, wall time, throughput).
    """
    import torch

    from gr_drl_ros.training.nav_env import NavEnv, heading_controller
    from gr_drl_ros.core.td3 import TD3, ReplayBuffer
    from sim_bridge.world_config import load_world

    torch.set_num_threads(cfg.threads)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(cfg.seed)
    names = [w for w, _ in cfg.worlds]
    probs = np.array([p for _, p in cfg.worlds], dtype=float)
    probs /= probs.sum()
    envs = [NavEnv(load_world(w), seed=cfg.seed * 7919 + i, max_steps=cfg.max_episode_steps,
                   random_moving=True) for i, w in enumerate(names)]
    spec = envs[0].spec
    if any(e.spec != spec for e in envs):
        raise ValueError("training worlds must share the robot and laser (state spec differs)")
    agent = TD3(spec, cfg.td3(), seed=cfg.seed)
    buf = ReplayBuffer(spec.dim, 2, min(cfg.buffer_size, cfg.total_steps), seed=cfg.seed)
    extra_base = {"train_config": {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(cfg).items()},
                  "reward": asdict(envs[0].reward_cfg)}

    rows, recent = [], []
    best_key, best = None, None
    t0 = time.time()
    env = envs[int(rng.choice(len(envs), p=probs))]
    obs, _ = env.reset(seed=int(rng.integers(2**31)))
    guided = rng.random() < cfg.guided_fraction
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=cfg.total_steps, desc=f"seed {cfg.seed}", unit="step", mininterval=2.0)
    ep_count, update_debt, last_losses = 0, 0.0, {}
    for step in range(1, cfg.total_steps + 1):
        if step <= cfg.start_steps:
            if guided:
                a = np.clip(heading_controller(env) + rng.normal(0, 0.3, 2), -1, 1).astype(np.float32)
            else:
                a = rng.uniform(-1, 1, 2).astype(np.float32)
        else:
            a = agent.act(obs) + rng.normal(0, cfg.expl_noise, 2)
            a = np.clip(a, -1, 1).astype(np.float32)
        obs2, r, term, trunc, info = env.step(a)
        buf.add(obs, a, r, obs2, term)
        obs = obs2
        if term or trunc:
            ep_count += 1
            recent = (recent + [info["event"] == "goal"])[-100:]
            env = envs[int(rng.choice(len(envs), p=probs))]
            obs, _ = env.reset(seed=int(rng.integers(2**31)))
            guided = rng.random() < cfg.guided_fraction
        if step > cfg.start_steps:
            update_debt += cfg.updates_per_step
            while update_debt >= 1.0:
                last_losses = agent.update(buf.sample(cfg.batch_size))
                update_debt -= 1.0
        if bar is not None:
            bar.update(1)
            if step % 1000 == 0:
                bar.set_postfix(ep=ep_count, succ=f"{np.mean(recent) if recent else 0:.2f}")
        if step % cfg.eval_every == 0 or step == cfg.total_steps:
            per = max(1, cfg.eval_episodes // len(cfg.eval_worlds))
            evals = [evaluate_policy(agent.act, w, per, EVAL_SEED0 + 100 * i, cfg.max_episode_steps)
                     for i, w in enumerate(cfg.eval_worlds)]
            succ = float(np.mean([e["success"] for e in evals]))
            coll = float(np.mean([e["collision_rate"] for e in evals]))
            row = {"step": step, "episodes": ep_count, "wall_s": round(time.time() - t0, 1),
                   "train_success_100": float(np.mean(recent)) if recent else 0.0,
                   "eval_success": succ, "eval_collision": coll,
                   **{f"eval_success_{e['world']}": e["success"] for e in evals},
                   "critic_loss": last_losses.get("critic_loss"), "updates": agent.updates}
            rows.append(row)
            log.info("step %d: eval success %.3f collision %.3f", step, succ, coll)
            if bar is not None:
                bar.write(f"seed {cfg.seed} step {step}: eval success {succ:.3f} collisions {coll:.3f} "
                          f"(train {row['train_success_100']:.2f})")
            key = (succ, -coll)
            extra = {**extra_base, "step": step, "eval": evals}
            if best_key is None or key > best_key:
                best_key, best = key, row
                agent.save(out / "best.pt", extra)
            agent.save(out / "last.pt", extra)
            _write_log(out, rows)
    if bar is not None:
        bar.close()
    for e in envs:
        e.close()
    wall = time.time() - t0
    summary = {"seed": cfg.seed, "best": best, "wall_s": round(wall, 1), "env_steps": cfg.total_steps,
               "updates": agent.updates, "steps_per_s": round(cfg.total_steps / wall, 1)}
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    (out / "config.yaml").write_text(yaml.safe_dump(extra_base["train_config"], sort_keys=False))
    return summary


def _write_log(out: Path, rows: list[dict]) -> None:
    keys = list(dict.fromkeys(k for r in rows for k in r))
    with open(out / "log.csv", "w", newline="") as f:
        w = csv.DictWriter(f, keys)
        w.writeheader()
        w.writerows(rows)
    try:
        plot_curve(rows, out / "curve.png")
    except Exception as e:  # a plotting problem must not lose the run
        log.warning("could not draw the learning curve: %s", e)


def plot_curve(rows: list[dict], path: Path) -> None:
    """Evaluation success and collision rate against environment steps."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    steps = [r["step"] for r in rows]
    fig, ax = plt.subplots(figsize=(6, 3.5))
    ax.plot(steps, [r["eval_success"] for r in rows], "o-", label="eval success")
    ax.plot(steps, [r["eval_collision"] for r in rows], "s--", label="eval collision")
    ax.plot(steps, [r["train_success_100"] for r in rows], ":", label="train success (last 100 ep.)")
    ax.set_xlabel("environment steps")
    ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(loc="center right", fontsize=8)
    ax.set_title("TD3 goal-conditioned navigation")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _run_seed(args: tuple) -> dict:
    cfg, out, progress = args
    logging.basicConfig(level=logging.WARNING)
    return train(cfg, out, progress)


HELDOUT_SEED0 = 100_000


def _evaluate_model(model: str, worlds: list[str], episodes: int) -> int:
    import torch

    from gr_drl_ros.core.td3 import ModelLoadError, load_policy

    torch.set_num_threads(1)
    try:
        pol = load_policy(model)
    except ModelLoadError as e:
        print(f"train_td3: error: {e}", file=sys.stderr)
        return 2
    t0 = time.time()
    for i, w in enumerate(worlds):
        r = evaluate_policy(pol.act, w, episodes, HELDOUT_SEED0 + 10_000 * i)
        print(f"{w}: {episodes} held-out episodes (seeds {HELDOUT_SEED0 + 10_000 * i}..): "
              f"success {r['success']:.3f}, collision {r['collision_rate']:.3f}, timeout {r['timeout_rate']:.3f}, "
              f"mean steps to goal {r['mean_steps_to_goal']}")
        print(json.dumps({"model": str(model), **r}))
    print(f"({time.time() - t0:.0f} s)")
    return 0


def main(argv: Optional[list[str]] = None) -> int:
    """``train_td3``: train one or several seeds and keep the best checkpoint."""
    p = argparse.ArgumentParser(prog="train_td3", description=__doc__.split("\n\n")[0])
    p.add_argument("--config", help="YAML file with TrainConfig fields")
    p.add_argument("--seeds", default=None, help="comma-separated seeds, trained in parallel processes")
    p.add_argument("--runs", default="runs/td3", help="folder for per-seed runs")
    p.add_argument("--out", default=None, help="copy the best checkpoint over all seeds here")
    p.add_argument("--no-progress", action="store_true")
    p.add_argument("--evaluate", metavar="MODEL", default=None,
                   help="only evaluate MODEL on held-out seeded episodes (seeds 100000..) and print rates")
    p.add_argument("--episodes", type=int, default=200, help="episodes per world for --evaluate")
    p.add_argument("--eval-world", action="append", default=None,
                   help="world for --evaluate (repeatable; default test_map and test_map_dynamic)")
    for f in fields(TrainConfig):
        if f.name in ("worlds", "eval_worlds"):
            continue
        p.add_argument(f"--{f.name.replace('_', '-')}", type=type(f.default), default=None,
                       help=f"(default {f.default})")
    a = p.parse_args(argv)
    if a.evaluate:
        return _evaluate_model(a.evaluate, a.eval_world or ["test_map", "test_map_dynamic"], a.episodes)
    try:
        cfg = TrainConfig()
        if a.config:
            cfg = config_from_dict(yaml.safe_load(Path(a.config).read_text()) or {}, cfg)
        over = {f.name: getattr(a, f.name) for f in fields(TrainConfig)
                if f.name not in ("worlds", "eval_worlds") and getattr(a, f.name) is not None}
        cfg = replace(cfg, **over)
    except (OSError, ValueError, TypeError, yaml.YAMLError) as e:
        print(f"train_td3: error: {e}", file=sys.stderr)
        return 2
    seeds = [int(s) for s in a.seeds.split(",")] if a.seeds else [cfg.seed]
    jobs = [(replace(cfg, seed=s), Path(a.runs) / f"seed{s}", not a.no_progress) for s in seeds]
    if len(jobs) == 1:
        results = [_run_seed(jobs[0])]
    else:
        with mp.get_context("spawn").Pool(min(len(jobs), os.cpu_count() or 1)) as pool:
            results = pool.map(_run_seed, jobs)
    for r in results:
        b = r["best"] or {}
        print(f"seed {r['seed']}: best eval success {b.get('eval_success')} at step {b.get('step')}, "
              f"wall {r['wall_s']} s, {r['steps_per_s']} env steps/s")
    best = max(results, key=lambda r: ((r["best"] or {}).get("eval_success", -1),
                                       -(r["best"] or {}).get("eval_collision", 1)))
    if a.out:
        src = Path(a.runs) / f"seed{best['seed']}" / "best.pt"
        Path(a.out).parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(src, a.out)
        print(f"best: seed {best['seed']} -> {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
