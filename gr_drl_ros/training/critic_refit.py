"""Refit the critic of a trained policy on the drives of many other robots (issue 14).

A TD3 critic is accurate where its own actor drives: it has seen little besides the actor's
actions, so at a given state Q hardly varies with the action and V(s) = Q(s, mu(s)) is wrong
on the states another robot visits. The recogniser scores exactly those states and actions.
This module keeps the trained actor mu and fits the critic again by policy evaluation,

    Q(s, a, g) <- r(s, a, s', g) + gamma * min(Q1', Q2')(s', mu(s', g) + clipped noise, g),

on transitions of a *tuning set* of drivers — the recogniser's own actor and planner, DWA and
joystick agents of the zoo with other parameters than the evaluation instances, a part of the
episodes with action noise — in layouts of the training world family only (never an
evaluation map). Every transition is relabelled with several goals (the driver's own, goals
drawn like the training episodes' and points the robot reached later), and its reward is
recomputed for each with the training reward (:class:`~gr_drl_ros.training.nav_env.RewardConfig`),
so the critic learns what an action is worth for goals the robot is *not* heading to, the
question the recogniser asks of every candidate.

The result is a checkpoint of the same format with the same actor and the new critic; its
metadata (``extra.critic_refit``) records the source model, the drivers, the data and the fit.
It prints, on held-out episodes of the same drivers, the critic's error against the
discounted returns of the drives actually driven (for the driver's own goal) and the spread
of Q over the action grid, before and after.

    python -m gr_drl_ros.training.critic_refit --model models/gr_drl_td3.pt --out out/refit/refit.pt
"""

from __future__ import annotations

import argparse
import copy
import logging
import math
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Optional, Sequence

import numpy as np

from gr_drl_ros.core.state import StateSpec, build_states, cmd_to_action, laser_sectors
from gr_drl_ros.training.nav_env import NavEnv, RewardConfig

log = logging.getLogger(__name__)

#: the drivers of the refit: never the zoo's evaluation instances (their default parameters and
#: the second shipped policy), but the same kinds with other parameters, and the recogniser's
#: own actor
TUNING_AGENTS = (
    "self",
    "planner:speed=0.35,lookahead=0.8,inflation=0.25",
    "planner:speed=0.5,lookahead=0.45,rotate_angle=0.6",
    "dwa:speed=0.4,heading_weight=1.2,sim_time=1.2",
    "teleop:speed=0.35,wrong_turn_prob=0.5,steer_gain=2.0",
    "teleop:speed=0.5,steer_gain=3.5,pause_rate=0.06",
)

TARGETS = ("actor", "expectile")


@dataclass(frozen=True)
class RefitConfig:
    """What data the critic is refitted on and how."""

    episodes: int = 360  #: driven episodes (agents in turn), the last ``holdout`` fraction held out
    holdout: float = 0.1  #: fraction of episodes kept out of the fit for the printed checks
    seed: int = 0  #: seeds the layouts, starts, goals, noise and the fit
    agents: tuple = TUNING_AGENTS
    noisy_fraction: float = 0.5  #: fraction of episodes whose commands get Gaussian noise
    noise: float = 0.3  #: std of that noise, actor units
    random_goals: int = 4  #: relabelled goals drawn like a training episode's goal
    hindsight_goals: int = 2  #: relabelled goals at points the robot reached later
    max_steps: int = 300  #: step cap of a drive (as in training)
    moving_max: int = 4  #: moving obstacles per layout, drawn in 0..moving_max
    updates: int = 30_000  #: gradient steps of the fit
    batch: int = 256
    lr: float = 3e-4
    tau: float = 0.005  #: Polyak rate of the target critic
    policy_noise: float = 0.2  #: target smoothing noise (TD3's), actor units
    noise_clip: float = 0.5
    #: the TD target's next value: ``actor`` = min Q'(s', mu(s')), the value of the trained actor
    #: from s' on (policy evaluation); ``expectile`` = V(s'), a value network fitted to the upper
    #: ``expectile`` of Q'(s, a) over the data's actions (implicit Q-learning, Kostrikov et al.
    #: 2021): the value of the best behaviour the drivers show, never of an action no driver took
    target: str = "actor"
    expectile: float = 0.8
    reward: RewardConfig = field(default_factory=RewardConfig)

    def __post_init__(self):
        for name in ("episodes", "updates", "batch", "max_steps"):
            if getattr(self, name) < 1:
                raise ValueError(f"RefitConfig.{name} must be >= 1, got {getattr(self, name)}")
        if not 0.0 <= self.holdout < 1.0:
            raise ValueError(f"RefitConfig.holdout must be in [0, 1), got {self.holdout}")
        if not 0.0 <= self.noisy_fraction <= 1.0:
            raise ValueError(f"RefitConfig.noisy_fraction must be in [0, 1], got {self.noisy_fraction}")
        if not (math.isfinite(self.noise) and self.noise >= 0.0):
            raise ValueError(f"RefitConfig.noise must be a finite number >= 0, got {self.noise}")
        if not self.agents:
            raise ValueError("RefitConfig.agents must not be empty")
        if self.target not in TARGETS:
            raise ValueError(f"RefitConfig.target must be one of {', '.join(TARGETS)}, got {self.target!r}")
        if not 0.5 <= self.expectile < 1.0:
            raise ValueError(f"RefitConfig.expectile must be in [0.5, 1), got {self.expectile}")


# ---- driving ----------------------------------------------------------------------------


@dataclass
class Drive:
    """One driven episode: T commands, T + 1 poses and scans (the last after the last command)."""

    agent: str
    poses: np.ndarray  #: (T + 1, 3)
    sectors: np.ndarray  #: (T + 1, sectors) normalised laser sectors
    clearance: np.ndarray  #: (T + 1,) closest laser return minus the robot radius, m
    cmds: np.ndarray  #: (T, 2) applied commands (v, omega)
    collided: bool  #: the last command ended in a collision
    goals: np.ndarray  #: (K, 2) goals to label with; row 0 is the driver's own
    goal_tolerance: float  #: the world's goal tolerance, m
    dt: float  #: the world's control period, s


def drive_episode(model: str, agent_spec: str, layout_seed: int, episode_seed: int, cfg: RefitConfig) -> Drive:
    """Drive one episode of a tuning agent in a training-family layout and record it."""
    from gr_drl_ros.evaluation.agents import ZooAgent
    from sim_bridge.world_family import VALIDATION_SEED0, generate_world

    if not 0 <= layout_seed < VALIDATION_SEED0:
        raise ValueError(f"layout seed {layout_seed} is not a training seed of the world family")
    rng = np.random.default_rng([cfg.seed, episode_seed])
    world_cfg = generate_world(layout_seed, moving=int(rng.integers(0, cfg.moving_max + 1)))
    env = NavEnv(world_cfg, seed=episode_seed, max_steps=cfg.max_steps, reward=cfg.reward, near_wall_goals=0.25)
    try:
        env.reset(seed=episode_seed)
        world, spec = env.world, env.state_spec
        goal = world.goal
        start = world.pose
        goals = [(goal.x, goal.y)]
        for _ in range(cfg.random_goals):
            _, g = env.draw_start_goal(start)  # the training episodes' goal distribution
            goals.append((g.x, g.y))
        driver = ZooAgent(agent_spec, model).drive(world, goal, episode_seed)
        noisy = rng.random() < cfg.noisy_fraction
        poses, scans, cmds, collided = [world.pose], [world.scan()], [], False
        for _ in range(cfg.max_steps):
            step = driver.step(poses[-1], scans[-1])
            if step.reached:
                break
            v, omega = step.v, step.omega
            if noisy:
                a = cmd_to_action(np.array([v, omega]), spec) + rng.normal(0.0, cfg.noise, 2)
                a = np.clip(a, -1.0, 1.0)
                v, omega = spec.v_max * (a[0] + 1.0) / 2.0, spec.omega_max * a[1]
            v, omega = world.clamp_command(float(v), float(omega))
            res = world.step(v, omega)
            cmds.append((world.v, world.omega))
            poses.append(world.pose)
            scans.append(world.scan())
            if res.collided:
                collided = True
                break
        poses_a = np.asarray(poses, dtype=np.float64)
        T = len(cmds)
        if T > 2 and cfg.hindsight_goals:
            later = rng.integers(max(1, T // 3), T + 1, cfg.hindsight_goals)
            goals.extend(map(tuple, poses_a[later, :2]))
        scans_a = np.asarray(scans, dtype=np.float64)
        return Drive(agent_spec, poses_a, laser_sectors(scans_a, spec).astype(np.float32),
                     np.min(scans_a, -1) - world_cfg.robot.radius, np.asarray(cmds, dtype=np.float64).reshape(-1, 2),
                     collided, np.asarray(goals, dtype=np.float64), world_cfg.goal_tolerance, world_cfg.dt)
    finally:
        env.close()


def _drive_job(job: tuple) -> Drive:
    import torch

    torch.set_num_threads(1)
    return drive_episode(*job)


def drive_all(model: str, cfg: RefitConfig, workers: int = 1, progress=None) -> list[Drive]:
    """The refit's episodes, agents in turn, layouts from the family's training seeds."""
    from sim_bridge.world_family import VALIDATION_SEED0

    rng = np.random.default_rng([cfg.seed, 0xC417])
    layout_seeds = rng.integers(0, VALIDATION_SEED0, cfg.episodes)
    jobs = [(model, cfg.agents[i % len(cfg.agents)], int(layout_seeds[i]), 7_000_000 + i, cfg)
            for i in range(cfg.episodes)]
    out = []
    if workers <= 1:
        for i, job in enumerate(jobs):
            out.append(_drive_job(job))
            if progress:
                progress(i + 1, len(jobs))
        return out
    import multiprocessing as mp

    with mp.get_context("spawn").Pool(workers) as pool:
        for i, d in enumerate(pool.imap(_drive_job, jobs)):
            out.append(d)
            if progress:
                progress(i + 1, len(jobs))
    return out


# ---- relabelled transitions ---------------------------------------------------------------


@dataclass
class Transitions:
    """(s, a, r, s', not_done) rows, float32, and the discounted return for the driver's goal."""

    s: np.ndarray
    a: np.ndarray
    r: np.ndarray
    s2: np.ndarray
    not_done: np.ndarray
    own_goal: np.ndarray  #: bool: the row is labelled with the driver's own goal
    #: discounted return of the rest of the drive (own-goal rows of drives that ended; else NaN)
    ret: np.ndarray

    def __len__(self) -> int:
        return len(self.r)

    @staticmethod
    def concat(parts: Sequence["Transitions"]) -> "Transitions":
        return Transitions(*(np.concatenate([getattr(p, f) for p in parts]) for f in
                             ("s", "a", "r", "s2", "not_done", "own_goal", "ret")))


def label(d: Drive, spec: StateSpec, rc: RewardConfig, gamma: float) -> Transitions:
    """Every step of a drive, for every goal of the drive, with the training reward.

    A goal already within the tolerance at the step's start gives no row (the episode would
    have ended); reaching it ends the episode for that goal (terminal, ``r_goal``); the
    collision ends it for every goal (``r_coll``).
    """
    T, G = len(d.cmds), len(d.goals)
    if T == 0:
        empty = np.zeros((0,), np.float32)
        return Transitions(np.zeros((0, spec.dim), np.float32), np.zeros((0, 2), np.float32), empty,
                           np.zeros((0, spec.dim), np.float32), empty, empty.astype(bool), empty)
    prev = np.vstack([[0.0, 0.0], d.cmds[:-1]])
    s = build_states(d.sectors[:-1], d.poses[:-1], prev, d.goals, spec)  # (T, G, dim)
    s2 = build_states(d.sectors[1:], d.poses[1:], d.cmds, d.goals, spec)
    dist = np.hypot(d.goals[None, :, 0] - d.poses[:, None, 0], d.goals[None, :, 1] - d.poses[:, None, 1])
    d0, d1 = dist[:-1], dist[1:]
    prox = np.maximum(0.0, 1.0 - d.clearance[1:] / rc.proximity_range)
    dense = (rc.speed * d.cmds[:, 0] / spec.v_max - rc.turn * np.abs(d.cmds[:, 1]) / spec.omega_max
             - rc.proximity * prox)
    r = rc.progress * (d0 - d1) / (spec.v_max * d.dt) + dense[:, None]
    done = d1 < d.goal_tolerance
    r = np.where(done, rc.r_goal, r)
    if d.collided:
        r[-1, :] = np.where(done[-1], rc.r_goal, rc.r_coll)  # a collision on arrival still counts as arrival
        done[-1, :] = True
    valid = d0 >= d.goal_tolerance
    # the discounted return of the drive for its own goal (column 0), from each step on
    ret = np.full((T, G), np.nan)
    acc = 0.0
    for t in range(T - 1, -1, -1):
        acc = r[t, 0] + (0.0 if done[t, 0] else gamma * acc)
        ret[t, 0] = acc
    if not (d.collided or done[-1, 0]):
        ret[:, 0] = np.nan  # a drive cut off by the step cap has no complete return
    own = np.zeros((T, G), bool)
    own[:, 0] = True
    a = np.broadcast_to(cmd_to_action(d.cmds, spec)[:, None, :], (T, G, 2))
    m = valid
    return Transitions(s[m], a[m].astype(np.float32), r[m].astype(np.float32), s2[m],
                       (~done[m]).astype(np.float32), own[m], ret[m].astype(np.float32))


# ---- the fit ------------------------------------------------------------------------------


def fit_critic(policy, data: Transitions, cfg: RefitConfig, gamma: float, progress=None):
    """Fit the critic on ``data`` (the target of ``cfg.target``), starting from the policy's critic.

    Returns:
        (critic, losses): the fitted critic (eval mode) and the TD loss every 1000 updates.
    """
    import torch
    import torch.nn.functional as F

    from gr_drl_ros.core.td3 import polyak_update, smoothed_target

    gen = torch.Generator().manual_seed(cfg.seed)
    torch.manual_seed(cfg.seed)
    critic = copy.deepcopy(policy.critic).train().requires_grad_(True)
    target = copy.deepcopy(critic).requires_grad_(False)
    opt = torch.optim.Adam(critic.parameters(), lr=cfg.lr)
    value = value_opt = None
    if cfg.target == "expectile":
        h = policy.cfg.hidden1
        value = torch.nn.Sequential(torch.nn.Linear(policy.spec.dim, h), torch.nn.ReLU(), torch.nn.Linear(h, h),
                                    torch.nn.ReLU(), torch.nn.Linear(h, 1))
        value_opt = torch.optim.Adam(value.parameters(), lr=cfg.lr)
    s, a, r, s2, nd = (torch.from_numpy(np.ascontiguousarray(x, dtype=np.float32))
                       for x in (data.s, data.a, data.r, data.s2, data.not_done))
    r, nd = r[:, None], nd[:, None]
    n = len(r)
    losses, running = [], 0.0
    for i in range(cfg.updates):
        idx = torch.randint(0, n, (cfg.batch,), generator=gen)
        sb, ab, nb = s[idx], a[idx], s2[idx]
        if value is None:
            with torch.no_grad():
                y = smoothed_target(policy.actor, target, r[idx], nb, nd[idx], gamma, cfg.policy_noise,
                                    cfg.noise_clip, gen)
        else:
            with torch.no_grad():
                q_data = torch.minimum(*target(sb, ab))
            u = q_data - value(sb)
            value_loss = (torch.abs(cfg.expectile - (u < 0).float()) * u * u).mean()
            value_opt.zero_grad(set_to_none=True)
            value_loss.backward()
            value_opt.step()
            with torch.no_grad():
                y = r[idx] + nd[idx] * gamma * value(nb)
        q1, q2 = critic(sb, ab)
        loss = F.mse_loss(q1, y) + F.mse_loss(q2, y)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        polyak_update(critic, target, cfg.tau)
        running += loss.item()
        if (i + 1) % 1000 == 0:
            losses.append(running / 1000)
            running = 0.0
            if progress:
                progress(i + 1, cfg.updates, losses[-1])
    return critic.eval().requires_grad_(False), losses


def critic_checks(critic, data: Transitions, grid_n: int = 11) -> dict:
    """The critic against held-out drives: Q1 at the driven action minus the drive's discounted
    return (own-goal rows; the return of the drive actually driven, a lower bound of what an
    optimal continuation earns), and the spread (max - min) of Q1 over the action grid."""
    import torch

    from gr_drl_ros.core.recognizer import action_grid

    own = data.own_goal & np.isfinite(data.ret)
    with torch.no_grad():
        q = critic(torch.from_numpy(data.s[own]), torch.from_numpy(data.a[own]))[0].numpy()[:, 0]
        rng = np.random.default_rng(0)
        pick = rng.choice(len(data), min(500, len(data)), replace=False)
        grid = torch.from_numpy(action_grid(grid_n).astype(np.float32))
        ss = torch.from_numpy(data.s[pick])
        qg = critic(ss.repeat_interleave(len(grid), 0), grid.repeat(len(pick), 1))[0].numpy().reshape(len(pick), -1)
    out = {"rows": int(own.sum()), "q_minus_return_mean": math.nan, "q_minus_return_rmse": math.nan,
           "q_return_corr": math.nan, "q_spread_over_grid_median": float(np.median(qg.max(1) - qg.min(1)))}
    if own.sum() > 2:  # (no drive of the held-out set ended: no complete return to compare with)
        err = q - data.ret[own]
        out.update(q_minus_return_mean=float(err.mean()), q_minus_return_rmse=float(np.sqrt(np.mean(err ** 2))),
                   q_return_corr=float(np.corrcoef(q, data.ret[own])[0, 1]))
    return out


def refit(model: str, out: str, cfg: RefitConfig, workers: int = 1) -> dict:
    """Drive, label, fit and save; returns the report (also stored in the checkpoint)."""
    import torch

    from gr_drl_ros import paths
    from gr_drl_ros.core.td3 import load_policy
    from gr_drl_ros.evaluation.drivers import file_digest
    from sim_bridge.world_family import FamilyConfig

    model = str(paths.resolve(model))
    policy = load_policy(model)
    fam = FamilyConfig()
    t0 = time.time()
    drives = drive_all(model, cfg, workers, lambda i, n: i % 20 == 0 and log.info("driven %d/%d", i, n))
    t_drive = time.time() - t0
    gamma = policy.cfg.gamma
    labelled = [label(d, policy.spec, cfg.reward, gamma) for d in drives]
    n_fit = int(round(len(drives) * (1.0 - cfg.holdout)))
    train, held = Transitions.concat(labelled[:n_fit]), Transitions.concat(labelled[n_fit:] or labelled[-1:])
    log.info("%d drives in %.0f s: %d rows to fit, %d held out", len(drives), t_drive, len(train), len(held))
    before = critic_checks(policy.critic, held)
    t1 = time.time()
    critic, losses = fit_critic(policy, train, cfg, gamma,
                                lambda i, n, l: i % 5000 == 0 and log.info("update %d/%d, TD loss %.3f", i, n, l))
    after = critic_checks(critic, held)
    events = {}
    for d in drives:
        reached = not d.collided and len(d.cmds) < cfg.max_steps
        key = "goal" if reached else ("collision" if d.collided else "timeout")
        events.setdefault(d.agent, {}).setdefault(key, 0)
        events[d.agent][key] += 1
    report = {"source_model": Path(model).name, "source_sha256": file_digest(model),
              "config": {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(cfg).items()},
              "training_worlds": ["family"], "family_kinds": list(fam.kinds),
              "drives": len(drives), "rows_fit": len(train), "rows_held_out": len(held),
              "events_per_agent": events, "drive_seconds": round(t_drive, 1),
              "fit_seconds": round(time.time() - t1, 1), "td_loss_per_1000": [round(x, 4) for x in losses],
              "held_out_before": before, "held_out_after": after}
    ck = torch.load(model, map_location="cpu", weights_only=True)
    ck["critic"] = critic.state_dict()
    extra = dict(ck.get("extra") or {})
    extra["critic_refit"] = report
    ck["extra"] = extra
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(out).with_suffix(".tmp")
    torch.save(ck, tmp)
    tmp.replace(out)
    return report


def main(argv: Optional[Sequence[str]] = None) -> int:
    ap = argparse.ArgumentParser(prog="critic_refit", description=__doc__.splitlines()[0])
    ap.add_argument("--model", default=None, help="the trained policy (default: the shipped model)")
    ap.add_argument("--out", required=True, help="where the refitted checkpoint goes")
    ap.add_argument("--workers", type=int, default=1, help="processes that drive the episodes")
    base = RefitConfig()
    for name in ("episodes", "updates", "batch", "seed", "random_goals", "hindsight_goals"):
        ap.add_argument("--" + name.replace("_", "-"), type=int, default=getattr(base, name))
    for name in ("noise", "noisy_fraction", "lr", "holdout"):
        ap.add_argument("--" + name.replace("_", "-"), type=float, default=getattr(base, name))
    ap.add_argument("--target", choices=TARGETS, default=base.target, help="the TD target's next value")
    ap.add_argument("--expectile", type=float, default=base.expectile)
    ap.add_argument("--agent", action="append", default=None,
                    help="a tuning driver (zoo spec), repeatable (default: TUNING_AGENTS)")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s")
    import torch

    from gr_drl_ros import paths

    torch.set_num_threads(1)
    try:
        cfg = RefitConfig(episodes=args.episodes, updates=args.updates, batch=args.batch, seed=args.seed,
                          random_goals=args.random_goals, hindsight_goals=args.hindsight_goals,
                          noise=args.noise, noisy_fraction=args.noisy_fraction, lr=args.lr, holdout=args.holdout,
                          target=args.target, expectile=args.expectile,
                          agents=tuple(args.agent) if args.agent else TUNING_AGENTS)
    except ValueError as e:
        print(f"critic_refit: {e}", file=sys.stderr)
        return 2
    report = refit(args.model or paths.default_model(), args.out, cfg, args.workers)
    b, a = report["held_out_before"], report["held_out_after"]
    print(f"critic refit of {report['source_model']}: {report['drives']} drives "
          f"({report['drive_seconds']:.0f} s), {report['rows_fit']} rows, {cfg.updates} updates "
          f"({report['fit_seconds']:.0f} s) -> {args.out}")
    print("held-out drives (driver's own goal)      before    after")
    for key in ("q_minus_return_mean", "q_minus_return_rmse", "q_return_corr", "q_spread_over_grid_median"):
        print(f"  {key:<38} {b[key]:8.3f} {a[key]:8.3f}")
    for agent, ev in report["events_per_agent"].items():
        print(f"  {agent}: {ev}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
