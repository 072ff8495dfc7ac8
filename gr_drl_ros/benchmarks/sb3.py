"""``benchmark sb3``: our TD3 trainer beside Stable-Baselines3's TD3 on the same environment,
the same number of steps, the same seeds, the same checkpoint selection and the same held-out
evaluation, success rates side by side.

Both train on :class:`~gr_drl_ros.training.nav_env.NavEnv` over the training world family
(:func:`gr_drl_ros.training.worlds.make_env` of ``TrainConfig().worlds``: a new procedurally
generated layout every episode). Both are evaluated every ``--eval-every`` steps on the same
seeded episodes of the family's validation layouts, and keep the checkpoint with the best
validation success (then fewer collisions), as ``train_td3`` does; the kept one is then run on
seeded episodes of held-out evaluation maps that neither saw nor selected on.

SB3 gets our hyper-parameters where it has them (two hidden layers of ``hidden1``-``hidden2``,
learning rates, batch, discount, Polyak factor, target smoothing noise and clip, policy delay,
one update per step, Gaussian exploration noise, ``start_steps`` random warm-up steps, a
replay buffer as large as the run). What only our trainer has, and so differs:

- its warm-up drives half of the episodes with the guide controller (noisy go-to-goal around
  what the laser sees) instead of uniform random actions (``guided_fraction``);
- the actor's pre-tanh activation penalty (``preact_penalty``);
- its critic adds the action after the first layer (the paper's network), SB3's at the input.

Run (background; minutes per run: a run is ``--steps`` environment steps and as many updates)::

    benchmark sb3 --steps 50000 --seeds 0,1,2 --out out/sb3_compare
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import sys
import time
from dataclasses import replace
from pathlib import Path
from typing import Optional

import numpy as np

TRAINERS = ("ours", "sb3")
#: held-out evaluation: maps neither trainer saw or selected on, seeds of their own
HELDOUT_WORLDS = ("test_map", "test_map_dynamic", "eval_rooms", "eval_corridor_dynamic")
HELDOUT_SEED0 = 200_000


def run_config(steps: int, seed: int, eval_every: int, eval_episodes: int):
    """The :class:`~gr_drl_ros.training.train.TrainConfig` both trainers follow."""
    from gr_drl_ros.training.train import TrainConfig

    return replace(TrainConfig(), seed=seed, total_steps=steps, eval_every=eval_every, eval_episodes=eval_episodes,
                   start_steps=min(TrainConfig().start_steps, steps // 2))


def _select(rows: list[dict]) -> dict:
    """The row ``train_td3`` would keep (:func:`gr_drl_ros.training.train.selection_key`; the first of equals)."""
    from gr_drl_ros.training.train import selection_key

    return max(rows, key=selection_key)


def _validation_row(act, cfg, step: int, wall: float) -> dict:
    from gr_drl_ros.training.train import _evaluate_for_selection

    evals = _evaluate_for_selection(act, cfg)
    return {"step": step, "wall_s": round(wall, 1),
            "eval_success": float(np.mean([e["success"] for e in evals])),
            "eval_collision": float(np.mean([e["collision_rate"] for e in evals]))}


def _heldout(act, episodes: int, max_steps: int) -> dict:
    from gr_drl_ros.training.worlds import evaluate_policy

    return {w: evaluate_policy(act, w, episodes, HELDOUT_SEED0 + 10_000 * i, max_steps)["success"]
            for i, w in enumerate(HELDOUT_WORLDS)}


def train_ours(cfg, out: Path, heldout_episodes: int) -> dict:
    """Our trainer, as ``train_td3`` runs it; its best checkpoint on the held-out maps."""
    from gr_drl_ros.core.td3 import load_policy
    from gr_drl_ros.training.train import train

    t0 = time.time()
    train(cfg, out, progress=False)
    wall = time.time() - t0
    import csv

    with open(out / "log.csv") as f:
        rows = [{k: float(v) for k, v in r.items() if k in ("step", "wall_s", "eval_success", "eval_collision")}
                for r in csv.DictReader(f)]
    best = _select(rows)
    policy = load_policy(str(out / "best.pt"))
    return {"trainer": "ours", "seed": cfg.seed, "curve": rows, "selected": best, "train_wall_s": round(wall, 1),
            "heldout": _heldout(policy.act, heldout_episodes, cfg.max_episode_steps)}


def train_sb3(cfg, out: Path, heldout_episodes: int) -> dict:
    """Stable-Baselines3's TD3 with the same settings (see the module); the same selection."""
    import torch
    from stable_baselines3 import TD3
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.noise import NormalActionNoise

    from gr_drl_ros.training.train import selection_key
    from gr_drl_ros.training.worlds import make_env

    td3 = cfg.td3
    if len(cfg.worlds) != 1:
        raise ValueError("benchmark sb3 trains on one world entry (the default family)")
    if td3.lr_actor != td3.lr_critic:
        raise ValueError("SB3's TD3 has one learning rate; TrainConfig's actor and critic rates differ")
    torch.set_num_threads(cfg.threads)
    env = make_env(cfg.worlds[0][0], cfg.seed * 7919, cfg)
    model = TD3("MlpPolicy", env, seed=cfg.seed, verbose=0, device="cpu",
                learning_rate=td3.lr_critic, buffer_size=min(cfg.buffer_size, cfg.total_steps),
                learning_starts=cfg.start_steps, batch_size=td3.batch_size, tau=td3.tau, gamma=td3.gamma,
                train_freq=1, gradient_steps=1, policy_delay=td3.policy_delay,
                target_policy_noise=td3.policy_noise, target_noise_clip=td3.noise_clip,
                action_noise=NormalActionNoise(np.zeros(2), np.full(2, cfg.expl_noise)),
                policy_kwargs={"net_arch": [td3.hidden1, td3.hidden2]})

    def act(obs: np.ndarray) -> np.ndarray:
        return model.predict(obs, deterministic=True)[0]

    rows: list[dict] = []
    t0 = time.time()
    best_key = None

    class Evaluate(BaseCallback):
        def _on_step(self) -> bool:
            nonlocal best_key
            step = self.num_timesteps
            if step % cfg.eval_every == 0 or step == cfg.total_steps:
                row = _validation_row(act, cfg, step, time.time() - t0)
                rows.append(row)
                key = selection_key(row)
                if best_key is None or key > best_key:
                    best_key = key
                    model.save(out / "best_sb3")
            return True

    out.mkdir(parents=True, exist_ok=True)
    model.learn(total_timesteps=cfg.total_steps, callback=Evaluate(), progress_bar=False)
    wall = time.time() - t0
    env.close()
    model = TD3.load(out / "best_sb3", device="cpu")
    return {"trainer": "sb3", "seed": cfg.seed, "curve": rows, "selected": _select(rows),
            "train_wall_s": round(wall, 1), "heldout": _heldout(act, heldout_episodes, cfg.max_episode_steps)}


def _run(job: tuple) -> dict:
    trainer, cfg, out, heldout_episodes = job
    import logging

    logging.basicConfig(level=logging.WARNING)
    fn = train_ours if trainer == "ours" else train_sb3
    result = fn(cfg, Path(out), heldout_episodes)
    (Path(out) / "result.json").write_text(json.dumps(result, indent=1))
    return result


def table(results: list[dict]) -> str:
    """The side-by-side Markdown table: one row per seed, then the means."""
    by = {(r["trainer"], r["seed"]): r for r in results}
    seeds = sorted({r["seed"] for r in results})
    head = ("| seed | " + " | ".join(f"{t} validation (step)" for t in TRAINERS) + " | "
            + " | ".join(f"{t} held-out" for t in TRAINERS) + " | " + " | ".join(f"{t} wall s" for t in TRAINERS) + " |")
    lines = [head, "|" + "---|" * (1 + 3 * len(TRAINERS))]

    def held(r):
        return float(np.mean(list(r["heldout"].values())))

    for s in seeds:
        rs = [by.get((t, s)) for t in TRAINERS]
        cells = [f"{r['selected']['eval_success']:.3f} ({int(r['selected']['step'])})" if r else "-" for r in rs]
        cells += [f"{held(r):.3f}" if r else "-" for r in rs]
        cells += [f"{r['train_wall_s']:.0f}" if r else "-" for r in rs]
        lines.append(f"| {s} | " + " | ".join(cells) + " |")
    means = []
    for t in TRAINERS:
        rs = [r for r in results if r["trainer"] == t]
        means.append(f"{np.mean([r['selected']['eval_success'] for r in rs]):.3f}" if rs else "-")
    held_means = [f"{np.mean([held(r) for r in results if r['trainer'] == t]):.3f}"
                  if any(r["trainer"] == t for r in results) else "-" for t in TRAINERS]
    lines.append("| mean | " + " | ".join(means + held_means) + " |" + " |" * len(TRAINERS))
    worlds = ", ".join(HELDOUT_WORLDS)
    lines.append(f"\nheld-out: mean success of the selected checkpoint over {worlds}")
    return "\n".join(lines)


def write_curves(results: list[dict], out: Path) -> list[Path]:
    """``curves.csv`` (trainer, seed, step, validation success and collisions) and
    ``curves.png`` (validation success against steps, one line per run)."""
    import csv

    rows = [{"trainer": r["trainer"], "seed": r["seed"], **c} for r in results for c in r["curve"]]
    with open(out / "curves.csv", "w", newline="") as f:
        w = csv.DictWriter(f, ["trainer", "seed", "step", "wall_s", "eval_success", "eval_collision"])
        w.writeheader()
        w.writerows(rows)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.5))
    seeds = sorted({r["seed"] for r in results})
    for r in results:  # one colour per seed, solid ours, dashed SB3
        style = "-" if r["trainer"] == "ours" else "--"
        ax.plot([c["step"] for c in r["curve"]], [c["eval_success"] for c in r["curve"]], style,
                color=f"C{seeds.index(r['seed']) % 10}", label=f"{r['trainer']} seed {r['seed']}")
    ax.set_xlabel("environment steps")
    ax.set_ylabel("validation success")
    ax.set_ylim(0, 1)
    ax.legend(fontsize=7)
    ax.set_title("our TD3 (solid) and Stable-Baselines3's (dashed), family validation layouts", fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "curves.png", dpi=100)
    plt.close(fig)
    return [out / "curves.csv", out / "curves.png"]


def main(argv: Optional[list[str]] = None) -> int:
    p = argparse.ArgumentParser(prog="benchmark sb3", description=__doc__.split("\n\n")[0])
    p.add_argument("--steps", type=int, default=50_000, help="environment steps per run")
    p.add_argument("--seeds", default="0,1,2", help="comma list of seeds (each trainer runs each)")
    p.add_argument("--eval-every", type=int, default=10_000, help="steps between validation evaluations")
    p.add_argument("--eval-episodes", type=int, default=40, help="validation episodes per evaluation")
    p.add_argument("--heldout-episodes", type=int, default=20, help="episodes per held-out map")
    p.add_argument("--trainers", default=",".join(TRAINERS), help="comma list of ours, sb3")
    p.add_argument("--jobs", type=int, default=2, help="runs in parallel (one core each)")
    p.add_argument("--out", default="out/sb3_compare", help="where each run and results.json go")
    a = p.parse_args(argv)
    try:
        seeds = [int(s) for s in a.seeds.split(",") if s.strip()]
        trainers = [t.strip() for t in a.trainers.split(",") if t.strip()]
        bad = [t for t in trainers if t not in TRAINERS]
        if bad or not trainers or not seeds:
            raise ValueError(f"--trainers takes {', '.join(TRAINERS)}; got {a.trainers!r}" if bad or not trainers
                             else "--seeds is empty")
        for name in ("steps", "eval_every", "eval_episodes", "heldout_episodes", "jobs"):
            if getattr(a, name) < 1:
                raise ValueError(f"--{name.replace('_', '-')} must be >= 1, got {getattr(a, name)}")
        if "sb3" in trainers:
            import stable_baselines3  # noqa: F401  (a clear error before any run starts)
    except ValueError as e:
        print(f"benchmark sb3: {e}", file=sys.stderr)
        return 2
    except ImportError:
        print("benchmark sb3: needs stable-baselines3 (pip install stable-baselines3==2.9.2, as in "
              "requirements.txt)", file=sys.stderr)
        return 2
    out = Path(a.out)
    jobs = [(t, run_config(a.steps, s, a.eval_every, a.eval_episodes), str(out / f"{t}_seed{s}"), a.heldout_episodes)
            for s in seeds for t in trainers]
    t0 = time.time()
    if a.jobs > 1:
        with mp.get_context("spawn").Pool(min(a.jobs, len(jobs))) as pool:
            results = pool.map(_run, jobs, chunksize=1)
    else:
        results = [_run(j) for j in jobs]
    doc = {"command": "benchmark sb3 " + " ".join(argv if argv is not None else sys.argv[1:]),
           "steps": a.steps, "seeds": seeds, "heldout_worlds": list(HELDOUT_WORLDS),
           "wall_s": round(time.time() - t0, 1), "results": results}
    out.mkdir(parents=True, exist_ok=True)
    (out / "results.json").write_text(json.dumps(doc, indent=1))
    write_curves(results, out)
    print(table(results))
    print(f"wrote {out / 'results.json'}, curves.csv, curves.png ({doc['wall_s']:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
