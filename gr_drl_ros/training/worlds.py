"""The worlds of training, checkpoint selection and held-out evaluation, and seeded episodes on them.

Training draws from the procedurally generated family (:mod:`sim_bridge.world_family`) or a
training world file; selection runs the family's validation layouts; the evaluation maps
(shipped worlds named ``test_map*`` or ``eval_*``) are for held-out evaluation only. No rclpy.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Callable, Optional

import numpy as np

if TYPE_CHECKING:
    from gr_drl_ros.training.train import TrainConfig

#: the evaluation maps: shipped worlds whose file name starts with one of these are held out
#: from training and checkpoint selection (train() refuses them)
EVALUATION_MAP_PREFIXES = ("test_map", "eval_")
FAMILY = "family"  #: world spec: a fresh procedurally generated layout every episode
FAMILY_VALIDATION = "family_validation"  #: eval spec: the family's validation layouts


def is_evaluation_map(name_or_path: str) -> bool:
    """Whether a world name or file is one of the held-out evaluation maps."""
    stem = Path(str(name_or_path)).stem
    return stem.startswith(EVALUATION_MAP_PREFIXES)


def evaluation_maps() -> list[str]:
    """The shipped evaluation maps (``test_map*``, ``eval_*``) by name, sorted."""
    from sim_bridge.world_config import WORLDS_DIR

    return sorted(p.stem for p in WORLDS_DIR.glob("*.yaml") if is_evaluation_map(p.stem))


def make_env(world: str, seed: int, cfg: "TrainConfig"):
    """The training environment of one ``worlds`` entry."""
    from gr_drl_ros.training.nav_env import NavEnv
    from sim_bridge.world_config import load_world
    from sim_bridge.world_family import generate_world

    if world == FAMILY or world.startswith(FAMILY + ":"):
        kind = world.partition(":")[2] or None
        layouts = lambda s: generate_world(s, kind)  # noqa: E731
        return NavEnv(layouts(seed), seed=seed, max_steps=cfg.max_episode_steps, reward=cfg.reward,
                      random_moving=True, layouts=layouts, near_wall_goals=cfg.near_wall_goals)
    return NavEnv(load_world(world), seed=seed, max_steps=cfg.max_episode_steps, reward=cfg.reward,
                  random_moving=True)


def _run_episodes(act, env, episodes, seed0, moving=None, worlds=None) -> dict:
    """Counts of how seeded episodes ended (``worlds[i]`` replaces the world of episode i)."""
    counts = {"goal": 0, "collision": 0, "timeout": 0}
    steps_to_goal = []
    for ep in range(episodes):
        if worlds is not None:
            env.set_world(worlds[ep])
        m = moving if worlds is None else worlds[ep].moving.count
        obs, _ = env.reset(seed=seed0 + ep, moving_count=m)
        while True:
            obs, _, term, trunc, info = env.step(act(obs))
            if term or trunc:
                break
        counts[info["event"]] += 1
        if info["event"] == "goal":
            steps_to_goal.append(env.stats.steps)
    n = max(episodes, 1)
    return {"episodes": episodes, **counts,
            "success": counts["goal"] / n, "collision_rate": counts["collision"] / n,
            "timeout_rate": counts["timeout"] / n,
            "mean_steps_to_goal": float(np.mean(steps_to_goal)) if steps_to_goal else None}


def evaluate_policy(act: Callable[[np.ndarray], np.ndarray], world: str, episodes: int, seed0: int,
                    max_steps: int = 300, moving: Optional[int] = None) -> dict:
    """Run the deterministic policy on seeded episodes of one world file.

    Returns:
        counts and rates of ``goal``, ``collision``, ``timeout`` and mean steps to the goal.
    """
    from gr_drl_ros.training.nav_env import NavEnv
    from sim_bridge.world_config import load_world

    env = NavEnv(load_world(world), seed=seed0, max_steps=max_steps)
    try:
        return {"world": world, **_run_episodes(act, env, episodes, seed0, moving=moving)}
    finally:
        env.close()


def validate_policy(act: Callable[[np.ndarray], np.ndarray], episodes: int, seed0: int,
                    max_steps: int = 300, near_wall_goals: float = 0.25) -> list[dict]:
    """Checkpoint selection: the policy on the family's validation layouts (one per episode,
    layout kinds in turn), half of them static and half with the family's moving obstacles.

    Returns:
        Two result dicts, ``family_validation_static`` and ``family_validation_dynamic``.
    """
    from gr_drl_ros.training.nav_env import NavEnv
    from sim_bridge.world_family import validation_worlds

    layouts = validation_worlds(episodes)
    static = [replace(w, moving=replace(w.moving, count=0)) for w in layouts[0::2]]
    dynamic = layouts[1::2]
    out = []
    for label, ws, s0 in (("static", static, seed0), ("dynamic", dynamic, seed0 + 50_000)):
        if not ws:
            continue
        env = NavEnv(ws[0], seed=s0, max_steps=max_steps, near_wall_goals=near_wall_goals)
        try:
            out.append({"world": f"{FAMILY_VALIDATION}_{label}", **_run_episodes(act, env, len(ws), s0, worlds=ws)})
        finally:
            env.close()
    return out
