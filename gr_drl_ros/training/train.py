"""Training of the goal-conditioned TD3 navigation policy: a config, a run you can call from a
test with tiny numbers, and the ``train_td3`` command line.

A run trains through :class:`gr_drl_ros.training.nav_env.NavEnv` on training worlds only (by
default a new layout of :mod:`sim_bridge.world_family` every episode), evaluates the
deterministic policy every ``eval_every`` steps on seeded episodes of the family's validation
layouts, keeps the checkpoint with the best evaluation success (ties broken by fewer
collisions), and writes a CSV log and a learning-curve PNG next to it. The evaluation maps
(``test_map*``, ``eval_*``) are refused as training or selection worlds; they are for
``train_td3 --evaluate`` only. Several seeds can run in parallel processes; the best of them
is copied to ``--out``. No rclpy.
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
from typing import Optional

import numpy as np
import yaml

from gr_drl_ros.training.worlds import (EVALUATION_MAP_PREFIXES, FAMILY, FAMILY_VALIDATION, evaluate_policy,  # noqa: F401
                                        evaluation_maps, is_evaluation_map, make_env, validate_policy)

log = logging.getLogger(__name__)


def _default_td3():
    from gr_drl_ros.core.td3 import TD3Config

    # batch 128 instead of TD3Config's 256: 1.4x more updates per second on the 2-core machine
    return TD3Config(batch_size=128)


def _default_reward():
    from gr_drl_ros.training.nav_env import RewardConfig

    return RewardConfig()


@dataclass(frozen=True)
class TrainConfig:
    """One training run. Every field can be set from YAML or a ``--field value`` flag
    (``td3`` fields by their own names, ``reward`` fields as ``--reward-NAME``)."""

    seed: int = 0  #: seeds torch, the replay buffer, exploration and the worlds
    total_steps: int = 120_000  #: environment steps
    start_steps: int = 10_000  #: warm-up steps before the policy acts (see ``guided_fraction``)
    #: fraction of warm-up episodes driven by :func:`~gr_drl_ros.training.nav_env.guide_controller`
    #: (go to the goal around what the laser sees) instead of uniform random actions: transitions
    #: that reach goals, so the critic sees the goal reward early
    guided_fraction: float = 0.5
    guide_noise: float = 0.15  #: std of the Gaussian noise on the guide's actions (actor units)
    updates_per_step: float = 1.0  #: gradient updates per environment step
    expl_noise: float = 0.2  #: std of the Gaussian exploration noise (actor units)
    #: weight of the penalty on the actor's pre-tanh activations (keeps tanh out of saturation,
    #: the cause of the stand-still-and-spin collapse; see gr_drl_ros/training/agent.py)
    preact_penalty: float = 0.05
    max_episode_steps: int = 300  #: truncation cap (not terminal)
    buffer_size: int = 1_000_000
    eval_every: int = 10_000  #: steps between evaluations
    eval_episodes: int = 40  #: fixed seeded episodes per evaluation, split over eval worlds
    #: training worlds and the fraction of episodes drawn in each: ``family`` (a new layout of
    #: sim_bridge.world_family every episode), ``family:KIND``, or a shipped/filed training world
    worlds: tuple = ((FAMILY, 1.0),)
    #: worlds of checkpoint selection: ``family_validation`` (layouts from the family's
    #: validation seeds, half static, half with moving obstacles) or training worlds
    eval_worlds: tuple = (FAMILY_VALIDATION,)
    near_wall_goals: float = 0.25  #: fraction of family episodes with the goal 0.05-0.45 m from a wall
    td3: object = field(default_factory=_default_td3)  #: TD3 hyper-parameters (a TD3Config)
    reward: object = field(default_factory=_default_reward)  #: reward weights (a RewardConfig)
    threads: int = 1  #: torch intra-op threads per run

    def __post_init__(self):
        for name in ("total_steps", "eval_every", "eval_episodes", "max_episode_steps", "buffer_size", "threads"):
            if getattr(self, name) < 1:
                raise ValueError(f"TrainConfig.{name} must be >= 1, got {getattr(self, name)}")
        for name in ("guided_fraction", "near_wall_goals"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"TrainConfig.{name} must be in [0, 1], got {getattr(self, name)}")
        if not self.worlds or not self.eval_worlds:
            raise ValueError("TrainConfig.worlds and eval_worlds must not be empty")

    def to_dict(self) -> dict:
        """Plain data (tuples as lists) for YAML and checkpoint metadata."""
        d = {f.name: getattr(self, f.name) for f in fields(self)}
        d["td3"], d["reward"] = asdict(self.td3), asdict(self.reward)
        d["worlds"] = [[w, p] for w, p in self.worlds]
        d["eval_worlds"] = list(self.eval_worlds)
        return d


def _td3_fields() -> set[str]:
    from gr_drl_ros.core.td3 import TD3Config

    return {f.name for f in fields(TD3Config)}


def _reward_fields() -> set[str]:
    from gr_drl_ros.training.nav_env import RewardConfig

    return {f.name for f in fields(RewardConfig)}


def config_from_dict(d: dict, base: TrainConfig = TrainConfig()) -> TrainConfig:
    """Overlay a mapping on a config, rejecting unknown keys by name.

    ``td3`` and ``reward`` are mappings of their own; TD3 fields may also be given at the
    top level (the flat form of older config files), reward fields as ``reward_NAME``.
    """
    if not isinstance(d, dict):
        raise ValueError(f"training config must be a mapping, got {type(d).__name__}")
    names = {f.name for f in fields(TrainConfig)}
    td3_names, reward_names = _td3_fields(), _reward_fields()
    d = dict(d)
    td3_over = dict(d.pop("td3", None) or {})
    reward_over = dict(d.pop("reward", None) or {})
    for k in list(d):
        if k in td3_names:
            td3_over[k] = d.pop(k)
        elif k.startswith("reward_") and k[len("reward_"):] in reward_names:
            reward_over[k[len("reward_"):]] = d.pop(k)
    bad = sorted(set(d) - names)
    if bad:
        raise ValueError(f"unknown training config field '{bad[0]}' (known: {sorted(names - {'td3', 'reward'})}, "
                         f"td3: {sorted(td3_names)}, reward_*: {sorted(reward_names)})")
    for label, over, known in (("td3", td3_over, td3_names), ("reward", reward_over, reward_names)):
        unknown = sorted(set(over) - known)
        if unknown:
            raise ValueError(f"unknown {label} field '{unknown[0]}' (known: {sorted(known)})")
    if "worlds" in d:
        d["worlds"] = tuple((str(w), float(p)) for w, p in
                            (d["worlds"].items() if isinstance(d["worlds"], dict) else d["worlds"]))
    if "eval_worlds" in d:
        d["eval_worlds"] = tuple(str(w) for w in d["eval_worlds"])
    d["td3"] = replace(base.td3, **td3_over)
    d["reward"] = replace(base.reward, **reward_over)
    return replace(base, **d)


def check_protocol(cfg: TrainConfig) -> None:
    """Refuse evaluation maps among the training or checkpoint-selection worlds.

    Raises:
        ValueError: naming the offending world.
    """
    for label, names in (("worlds", [w for w, _ in cfg.worlds]), ("eval_worlds", list(cfg.eval_worlds))):
        for w in names:
            if is_evaluation_map(w):
                raise ValueError(f"TrainConfig.{label}: '{w}' is an evaluation map (held out from training "
                                 f"and checkpoint selection; names starting with {list(EVALUATION_MAP_PREFIXES)})")
            if w.startswith(FAMILY) and w not in (FAMILY, FAMILY_VALIDATION):
                kind = w.partition(":")[2]
                from sim_bridge.world_family import KINDS

                if not w.startswith(FAMILY + ":") or kind not in KINDS:
                    raise ValueError(f"TrainConfig.{label}: unknown family world '{w}' (family, "
                                     f"{', '.join(FAMILY + ':' + k for k in KINDS)})")
            if label == "worlds" and w == FAMILY_VALIDATION:
                raise ValueError("TrainConfig.worlds: the validation layouts are for checkpoint selection only")


EVAL_SEED0 = 1_000  #: evaluation during training uses seeds 1000.. (held-out tests use 100000..)


def train(cfg: TrainConfig, out_dir: str | Path, progress: bool = True) -> dict:
    """Train one seed; write ``best.pt``, ``last.pt``, ``log.csv``, ``curve.png``, ``summary.json``.

    Returns:
        The summary (best evaluation, wall time, throughput).
    """
    import torch

    from gr_drl_ros.core.td3 import ReplayBuffer
    from gr_drl_ros.training.agent import TrainingTD3

    check_protocol(cfg)
    torch.set_num_threads(cfg.threads)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(cfg.seed)
    envs, probs = _training_envs(cfg)
    spec = envs[0].state_spec
    agent = TrainingTD3(spec, cfg.td3, seed=cfg.seed, preact_penalty=cfg.preact_penalty)
    buf = ReplayBuffer(spec.dim, 2, min(cfg.buffer_size, cfg.total_steps), seed=cfg.seed)
    extra_base = {"train_config": cfg.to_dict(), "reward": asdict(cfg.reward),
                  "selection": {"eval_worlds": list(cfg.eval_worlds), "eval_episodes": cfg.eval_episodes,
                                "eval_seed0": EVAL_SEED0, "rule": "best eval success, then fewer collisions"}}

    selection = _Selection(cfg, out, extra_base)
    recent: list = []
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
        a = _behaviour_action(cfg, step, guided, env, agent, obs, rng)
        obs2, r, term, trunc, info = env.step(a)
        buf.add(obs, a, r, obs2, term)  # truncation is not terminal: the target bootstraps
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
                last_losses = {**last_losses, **agent.update(buf.sample(cfg.td3.batch_size))}
                update_debt -= 1.0
        if bar is not None:
            bar.update(1)
            if step % 1000 == 0:
                bar.set_postfix(ep=ep_count, succ=f"{np.mean(recent) if recent else 0:.2f}")
        if step % cfg.eval_every == 0 or step == cfg.total_steps:
            selection.evaluate(agent, step, ep_count, time.time() - t0, recent, last_losses, bar)
    if bar is not None:
        bar.close()
    for e in envs:
        e.close()
    wall = time.time() - t0
    summary = {"seed": cfg.seed, "best": selection.best, "wall_s": round(wall, 1), "env_steps": cfg.total_steps,
               "updates": agent.updates, "steps_per_s": round(cfg.total_steps / wall, 1)}
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    (out / "config.yaml").write_text(yaml.safe_dump(extra_base["train_config"], sort_keys=False))
    return summary


def selection_key(row: dict) -> tuple:
    """How checkpoints are ranked: best evaluation success, then fewer collisions."""
    return row["eval_success"], -row["eval_collision"]


class _Selection:
    """Checkpoint selection while training: each evaluation is a row of ``log.csv``; the best
    by evaluation success, then fewer collisions, is ``best.pt``, the latest ``last.pt``."""

    def __init__(self, cfg: TrainConfig, out: Path, extra_base: dict):
        self.cfg, self.out, self.extra_base = cfg, out, extra_base
        self.rows: list[dict] = []
        self.best_key: Optional[tuple] = None
        self.best: Optional[dict] = None

    def evaluate(self, agent, step: int, episodes: int, elapsed_s: float, recent: list, last_losses: dict,
                 bar) -> None:
        evals = _evaluate_for_selection(agent.act, self.cfg)
        row = _evaluation_row(step, episodes, elapsed_s, recent, evals, last_losses, agent.updates)
        self.rows.append(row)
        log.info("step %d: eval success %.3f collision %.3f", step, row["eval_success"], row["eval_collision"])
        if bar is not None:
            bar.write(f"seed {self.cfg.seed} step {step}: eval success {row['eval_success']:.3f} collisions "
                      f"{row['eval_collision']:.3f} (train {row['train_success_100']:.2f})")
        key = selection_key(row)
        extra = {**self.extra_base, "step": step, "eval": evals}
        if self.best_key is None or key > self.best_key:
            self.best_key, self.best = key, row
            agent.save(self.out / "best.pt", extra)
        agent.save(self.out / "last.pt", extra)
        _write_log(self.out, self.rows)


def _behaviour_action(cfg: TrainConfig, step: int, guided: bool, env, agent, obs: np.ndarray,
                      rng: np.random.Generator) -> np.ndarray:
    """The action that drives the episode: the guide or uniform random during the warm-up, then
    the actor with Gaussian exploration noise (actor units, clipped to [-1, 1])."""
    from gr_drl_ros.training.nav_env import guide_controller

    if step <= cfg.start_steps:
        if guided:
            return np.clip(guide_controller(env) + rng.normal(0, cfg.guide_noise, 2), -1, 1).astype(np.float32)
        return rng.uniform(-1, 1, 2).astype(np.float32)
    return np.clip(agent.act(obs) + rng.normal(0, cfg.expl_noise, 2), -1, 1).astype(np.float32)


def _training_envs(cfg: TrainConfig) -> tuple[list, np.ndarray]:
    """One environment per ``worlds`` entry and the probabilities of drawing each."""
    probs = np.array([p for _, p in cfg.worlds], dtype=float)
    if (probs < 0).any() or probs.sum() <= 0:
        raise ValueError(f"TrainConfig.worlds: fractions must be >= 0 and not all 0, got {list(cfg.worlds)}")
    envs = [make_env(w, cfg.seed * 7919 + i, cfg) for i, (w, _) in enumerate(cfg.worlds)]
    if any(e.state_spec != envs[0].state_spec for e in envs):
        raise ValueError("training worlds must share the robot and laser (state spec differs)")
    return envs, probs / probs.sum()


def _evaluation_row(step: int, episodes: int, wall: float, recent: list, evals: list[dict], losses: dict,
                    updates: int) -> dict:
    """One line of ``log.csv``."""
    return {"step": step, "episodes": episodes, "wall_s": round(wall, 1),
            "train_success_100": float(np.mean(recent)) if recent else 0.0,
            "eval_success": float(np.mean([e["success"] for e in evals])),
            "eval_collision": float(np.mean([e["collision_rate"] for e in evals])),
            **{f"eval_success_{e['world']}": e["success"] for e in evals},
            "critic_loss": losses.get("critic_loss"), "preact_abs": losses.get("preact_abs"), "updates": updates}


def _evaluate_for_selection(act, cfg: TrainConfig) -> list[dict]:
    """The selection evaluation: ``eval_episodes`` split over ``eval_worlds``."""
    per = max(1, cfg.eval_episodes // len(cfg.eval_worlds))
    evals = []
    for i, w in enumerate(cfg.eval_worlds):
        if w == FAMILY_VALIDATION:
            evals += validate_policy(act, per, EVAL_SEED0 + 100 * i, cfg.max_episode_steps, cfg.near_wall_goals)
        else:
            evals.append(evaluate_policy(act, w, per, EVAL_SEED0 + 100 * i, cfg.max_episode_steps))
    return evals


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


def _flag(name: str) -> str:
    return "--" + name.replace("_", "-")


def _add_config_flags(p: argparse.ArgumentParser) -> None:
    """One flag per scalar field of TrainConfig, TD3Config (own names) and RewardConfig
    (``--reward-NAME``), defaults from the dataclasses."""
    base = TrainConfig()
    for f in fields(TrainConfig):
        if f.name in ("worlds", "eval_worlds", "td3", "reward"):
            continue
        p.add_argument(_flag(f.name), type=type(getattr(base, f.name)), default=None,
                       help=f"(default {getattr(base, f.name)})")
    for f in fields(base.td3):
        p.add_argument(_flag(f.name), type=type(getattr(base.td3, f.name)), default=None,
                       help=f"TD3 (default {getattr(base.td3, f.name)})")
    for f in fields(base.reward):
        p.add_argument(_flag("reward_" + f.name), dest="reward_" + f.name, type=float, default=None,
                       help=f"reward weight (default {getattr(base.reward, f.name)})")
    p.add_argument("--world", action="append", default=None, metavar="SPEC[=FRACTION]",
                   help=f"training world (repeatable; default {FAMILY}): {FAMILY}, {FAMILY}:KIND or a "
                        f"training world file; evaluation maps are refused")
    p.add_argument("--select-world", action="append", default=None, metavar="SPEC",
                   help=f"checkpoint-selection world (repeatable; default {FAMILY_VALIDATION})")


def _config_from_args(a: argparse.Namespace) -> TrainConfig:
    cfg = TrainConfig()
    if a.config:
        cfg = config_from_dict(yaml.safe_load(Path(a.config).read_text()) or {}, cfg)
    over = {k: v for k, v in vars(a).items()
            if v is not None and (k in {f.name for f in fields(TrainConfig)} or k in _td3_fields()
                                  or k.startswith("reward_"))}
    if a.world:
        over["worlds"] = [(w.partition("=")[0], float(w.partition("=")[2] or 1.0)) for w in a.world]
    if a.select_world:
        over["eval_worlds"] = list(a.select_world)
    cfg = config_from_dict(over, cfg)
    check_protocol(cfg)
    return cfg


def main(argv: Optional[list[str]] = None) -> int:
    """``train_td3``: train one or several seeds and keep the best checkpoint."""
    p = argparse.ArgumentParser(prog="train_td3", description=__doc__.split("\n\n")[0])
    p.add_argument("--config", help="YAML file with TrainConfig fields (td3: and reward: as mappings)")
    p.add_argument("--seeds", default=None, help="comma-separated seeds, trained in parallel processes")
    p.add_argument("--runs", default="runs/td3", help="folder for per-seed runs")
    p.add_argument("--out", default=None, help="copy the best checkpoint over all seeds here")
    p.add_argument("--no-progress", action="store_true")
    p.add_argument("--evaluate", metavar="MODEL", default=None,
                   help="only evaluate MODEL on held-out seeded episodes (seeds 100000..) and print rates")
    p.add_argument("--episodes", type=int, default=200, help="episodes per world for --evaluate")
    p.add_argument("--eval-world", action="append", default=None,
                   help="world for --evaluate (repeatable; default every evaluation map shipped: "
                        "test_map*, eval_*)")
    _add_config_flags(p)
    a = p.parse_args(argv)
    if a.evaluate:
        return _evaluate_model(a.evaluate, a.eval_world or evaluation_maps(), a.episodes)
    try:
        cfg = _config_from_args(a)
        seeds = [int(s) for s in a.seeds.split(",")] if a.seeds else [cfg.seed]
    except (OSError, ValueError, TypeError, yaml.YAMLError) as e:
        print(f"train_td3: error: {e}", file=sys.stderr)
        return 2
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
