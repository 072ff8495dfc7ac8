"""The informed observer: how early and how surely an observer that knows the robot can be right.

``evaluate bound``; issue 14 asks, where a target is out of reach, to report what limits it.

An observer that knows the observed robot completely (its program and parameters, the world,
the trial's seed) can do no better than drive the robot, in simulation, from the trial's start
towards every candidate goal, and keep the goals whose drives match what it has seen so far.
While the drives towards two goals are the same, nothing observed can tell those goals apart.
At a step where k goals still match:

- **1/k.** With a uniform prior the posterior is 1/k on each of them. Naming one of them is
  right with probability 1/k, and the log loss is log k. At any time chosen without knowing the
  goal, no recogniser that sees the same observations does better on average: this is the
  bound for such a time.
- **The shortest drive.** The matrix reads each drive at fractions of *its own* length (10 %,
  ..., 100 %), and the goal sets the length. A rule that names, among the goals it cannot tell
  apart, the one whose drive would be shortest (the goal reached first on the shared way) is
  then right through the whole ambiguity whenever that goal is the truth. It does better than
  1/k on these metrics without knowing more. Its accuracy is reported beside 1/k.

Neither is a proof about every rule. A rule fitted to the metric's reading times could score
higher still on the fraction-based metrics without seeing more; that says nothing about
recognition and is not reported. The figures cover:

- online accuracy (mean over 10 %, ..., 100 % of each drive);
- accuracy at 50 %;
- online log loss (log k);
- the time from which the observer is sure (k = 1), censored at the end of the drive.

**Which steps match.** Each step compares pose (x, y, yaw) and command (v, omega) with the
same step of the drive towards the other goal. With the default tolerances of 0, a match means
equal to the bit. A drive that ended earlier (its goal reached) stops matching at its end.
Non-zero tolerances (``--tol-xy`` metres, ``--tol-yaw`` radians, ``--tol-cmd`` m/s and rad/s)
give a coarser observer, one that cannot see differences below them. That observer is a
description of the geometry.

**What it means per robot.**

- For a grid planner the drives towards two goals are the same to the bit until the paths
  part: the paths from one start are branches of one shortest-path tree, and the follower's
  lookahead sees the same points. The figures then measure the layout's ambiguity for that robot.
- A policy or a controller that steers by the goal's bearing from the first step on commands
  differently for every goal at once, so at tolerance 0 its figures are near 1. An observer that
  knew that controller exactly could read the goal from the first command, which is what the own-actor
  check does for the recogniser's own policy (docs/recognizer.md).

The trials are the matrix's: trial ``i`` has seed ``seed0 + i`` and the true goal of
:func:`gr_drl_ros.evaluation.trajectories.balanced_goals`, so the drive towards the true goal is
the matrix's trial (``evaluate sweep --trials N --seed S``). Rolling out every goal costs
G times the matrix's rollouts. Nothing here is fitted; no recogniser is involved.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path
from typing import Callable, Optional, Sequence

import numpy as np

from gr_drl_ros.core.metrics import FRACTIONS
from gr_drl_ros.evaluation.trajectories import RolloutJob, _rollout_job, balanced_goals, each_result
from gr_drl_ros.evaluation.tuning import fraction_indices
from sim_bridge.world_config import evaluation_maps

#: the default maps: the held-out layouts of the matrix's headline (``eval_*``, static, then dynamic)
EVAL_MAPS = tuple(m for m in evaluation_maps() if m.startswith("eval_"))
EVAL_MAPS += tuple(f"{m}_dynamic" for m in EVAL_MAPS)


def matching(true: dict, other: dict, tol_xy: float = 0.0, tol_yaw: float = 0.0, tol_cmd: float = 0.0) -> np.ndarray:
    """(T,) bool: at which steps of the true drive the drive towards another goal still matches
    it, at every step so far (see the module docstring); ``true`` and ``other`` are rollouts
    (``pose`` (T, 3) and ``cmd`` (T, 2) arrays)."""
    tp, tc = np.asarray(true["pose"], float), np.asarray(true["cmd"], float)
    T = len(tp)
    n = min(T, len(other["pose"]))
    op, oc = np.asarray(other["pose"], float)[:n], np.asarray(other["cmd"], float)[:n]
    dyaw = np.abs(np.remainder(op[:, 2] - tp[:n, 2] + math.pi, 2 * math.pi) - math.pi)
    same = ((np.hypot(*(op[:, :2] - tp[:n, :2]).T) <= tol_xy) & (dyaw <= tol_yaw)
            & np.all(np.abs(oc - tc[:n]) <= tol_cmd, axis=1))
    out = np.zeros(T, bool)
    out[:n] = np.logical_and.accumulate(same)
    return out


def trial_bound(k: np.ndarray, dt: float, first_right: Optional[np.ndarray] = None) -> dict:
    """The informed observer's figures for one trial from ``k`` (T,), the goals matching at each
    step (the true one included): accuracy (1/k) and log loss (log k) at each of
    :data:`FRACTIONS`, and the time from which it is sure (the first step with k = 1; the
    drive's duration when never). With ``first_right`` (T,) bool, whether the matching goal whose
    drive is shortest is the true one, also that rule's accuracy (``accuracy_first``)."""
    k = np.asarray(k, float)
    T = len(k)
    duration = T * dt
    idx = fraction_indices(np.arange(T) * dt, duration).clip(0)
    sure = np.flatnonzero(k == 1)
    out = {"accuracy": 1.0 / k[idx], "log_loss": np.log(k[idx]),
           "sure_s": float(sure[0] * dt) if sure.size else duration, "sure": bool(sure.size)}
    if first_right is not None:
        out["accuracy_first"] = np.asarray(first_right, float)[idx]
    return out


def summarise(trials: Sequence[dict]) -> dict:
    """Means over trials: ``online_accuracy``, ``accuracy_at_50``, ``log_loss_online``,
    ``sure_s`` (censored), ``sure_rate``, ``accuracy_vs_fraction``, and where the trials have
    it the shortest-drive rule's ``online_accuracy_first``, ``accuracy_at_50_first`` and
    ``accuracy_vs_fraction_first``."""
    half = FRACTIONS.index(0.5)
    acc = np.array([t["accuracy"] for t in trials])
    out = {"n": len(trials), "online_accuracy": float(acc.mean()), "accuracy_at_50": float(acc[:, half].mean()),
           "log_loss_online": float(np.mean([t["log_loss"] for t in trials])),
           "sure_s": float(np.mean([t["sure_s"] for t in trials])),
           "sure_rate": float(np.mean([t["sure"] for t in trials])),
           "accuracy_vs_fraction": [float(a) for a in acc.mean(0)]}
    if all("accuracy_first" in t for t in trials):
        first = np.array([t["accuracy_first"] for t in trials])
        out.update(online_accuracy_first=float(first.mean()), accuracy_at_50_first=float(first[:, half].mean()),
                   accuracy_vs_fraction_first=[float(a) for a in first.mean(0)])
    return out


def rollouts(world_cfg, agent, n_trials: int, seed0: int, max_steps: int, workers: int = 1,
             progress: Optional[Callable[[int], None]] = None) -> tuple[np.ndarray, list]:
    """(true goals (N,), rollouts[i][g]: trial i driven towards goal g) for one world."""
    goals = list(world_cfg.goals)
    G = len(goals)
    true = balanced_goals(n_trials, G, seed0)
    jobs = [RolloutJob(world_cfg, agent, i * G + g, goals[g], seed0 + i, max_steps)
            for i in range(n_trials) for g in range(G)]
    out: dict = {}
    for index, r in each_result(_rollout_job, jobs, min(workers, len(jobs))):
        out[index] = r
        if progress:
            progress(1)
    return true, [[out[i * G + g] for g in range(G)] for i in range(n_trials)]


def trial_figures(g_true: int, per_goal: Sequence[dict], dt: float, tols: tuple = (0.0, 0.0, 0.0)) -> dict:
    """:func:`trial_bound` of one trial from its drives towards every goal (``per_goal[g_true]``
    is the trial itself), with the shortest-drive rule: at each step, the matching goal whose
    drive is shortest."""
    t = per_goal[g_true]
    match = np.array([matching(t, d, *tols) if g != g_true else np.ones(len(t["pose"]), bool)
                      for g, d in enumerate(per_goal)])
    lengths = np.array([len(d["pose"]) for d in per_goal], float)
    first = np.argmin(np.where(match, lengths[:, None], np.inf), axis=0)
    return trial_bound(match.sum(0), dt, first == g_true)


def world_bound(world_cfg, agent, n_trials: int, seed0: int = 0, max_steps: int = 500, workers: int = 1,
                tols: tuple = (0.0, 0.0, 0.0), progress=None) -> dict:
    """The summary (:func:`summarise`) of one agent on one world, with the shortest-drive rule
    (the module docstring) and ``reached``: the fraction of true drives that reached their goal."""
    from gr_drl_ros.evaluation.drivers import EVENTS

    true, drives = rollouts(world_cfg, agent, n_trials, seed0, max_steps, workers, progress)
    trials = []
    for g_true, per_goal in zip(true, drives):
        trials.append(trial_figures(int(g_true), per_goal, world_cfg.dt, tols))
    out = summarise(trials)
    out["reached"] = float(np.mean([per_goal[int(g)]["event"] == EVENTS.index("goal")
                                    for g, per_goal in zip(true, drives)]))
    return out


def render(results: dict) -> str:
    """A markdown table, one row per agent and map, and the means per variant."""
    lines = ["| agent | map | online acc: 1/k / shortest drive | acc @50 %: 1/k / shortest drive | online log loss "
             "(log k) | sure from s (censored, rate) | reached |", "|---|---|---|---|---|---|---|"]

    def row(agent: str, name: str, cells: list) -> str:
        def m(key: str) -> float:
            return float(np.mean([c.get(key, np.nan) for c in cells]))

        sure = f"{m('sure_s'):.1f} ({m('sure_rate'):.2f})"
        reached = f"{m('reached'):.2f}" if len(cells) == 1 else ""
        return (f"| {agent} | {name} | {m('online_accuracy'):.2f} / {m('online_accuracy_first'):.2f} | "
                f"{m('accuracy_at_50'):.2f} / {m('accuracy_at_50_first'):.2f} | {m('log_loss_online'):.2f} | "
                f"{sure} | {reached} |")

    for agent, maps in results.items():
        lines += [row(agent, name, [s]) for name, s in maps.items()]
    for agent, maps in results.items():
        for variant in ("static", "dynamic"):
            cells = [s for n, s in maps.items() if n.endswith("_dynamic") == (variant == "dynamic")]
            if cells:
                lines.append(row(agent, f"mean, {variant}", cells))
    return "\n".join(lines)


def render_beside(results: dict, matrix: dict, recognizers: Sequence[str] = ("default", "cost_fmm")) -> str:
    """A markdown table of the informed observer beside the recognisers of a matrix
    (``matrix.json`` of ``evaluate sweep --agent ...``, the same trials), mean over the maps of
    each variant: online accuracy and accuracy at 50 % as 1/k / shortest drive / recogniser ...,
    online log loss as log k / recogniser ..., and the time from which the observer is sure
    beside each recogniser's recognition time; the agents and maps the matrix lacks are left out."""
    cols = [("online acc", "online_accuracy"), ("acc @50 %", "accuracy_at_50"), ("log loss", "log_loss_online"),
            ("recognition s", "sure_s")]
    first = {"online_accuracy": "1/k / shortest drive", "accuracy_at_50": "1/k / shortest drive",
             "log_loss_online": "log k", "sure_s": "sure from"}
    head = " | ".join(f"{label}: {first[key]} / {' / '.join(f'`{r}`' for r in recognizers)}" for label, key in cols)
    lines = [f"| agent | maps | {head} |", "|---|---|" + "---|" * len(cols)]
    for agent, maps in results.items():
        for variant in ("static", "dynamic"):
            names = [n for n in maps if n.endswith("_dynamic") == (variant == "dynamic")
                     and all(n in matrix["cells"].get(r, {}).get(agent, {}) for r in recognizers)]
            if not names:
                continue
            parts = []
            for label, key in cols:
                vals = [np.mean([maps[n][key] for n in names])]
                if key in ("online_accuracy", "accuracy_at_50"):
                    vals.append(np.mean([maps[n].get(key + "_first", np.nan) for n in names]))
                vals += [np.mean([matrix["cells"][r][agent][n][label] for n in names]) for r in recognizers]
                parts.append(" / ".join(f"{v:.{1 if key == 'sure_s' else 2}f}" for v in vals))
            lines.append(f"| {agent} | {len(names)} {variant} | " + " | ".join(parts) + " |")
    return "\n".join(lines)


def fraction_curves(results: dict, matrix_dir: Optional[Path]) -> dict:
    """{agent: {label: accuracy at each of :data:`FRACTIONS`}}, mean over the maps: the informed
    observer's two answers and :data:`PLOTTED` from the matrix's per-agent ``sweep.json`` in
    ``matrix_dir`` where it has them (full observability, the same trials; none without it)."""
    from gr_drl_ros.evaluation.matrix import agent_slug

    out: dict = {}
    for agent, maps in results.items():
        curves = {"1/k": np.mean([m["accuracy_vs_fraction"] for m in maps.values()], axis=0)}
        if all("accuracy_vs_fraction_first" in m for m in maps.values()):
            curves["shortest drive"] = np.mean([m["accuracy_vs_fraction_first"] for m in maps.values()], axis=0)
        sweep = matrix_dir / agent_slug(agent) / "sweep.json" if matrix_dir is not None else None
        res = json.loads(sweep.read_text())["results"] if sweep is not None and sweep.is_file() else {}
        for rec, _ in PLOTTED:
            rows = [res[n]["sampling-100"][rec]["accuracy_vs_fraction"] for n in maps
                    if rec in res.get(n, {}).get("sampling-100", {})]
            if len(rows) == len(maps):
                curves[rec] = np.mean(rows, axis=0)
        out[agent] = curves
    return out


def render_fractions(curves: dict) -> str:
    """A markdown table of :func:`fraction_curves`: one row per agent and curve."""
    head = " | ".join(f"{round(100 * f)} %" for f in FRACTIONS)
    lines = [f"| agent | accuracy at | {head} |", "|---|---|" + "---|" * len(FRACTIONS)]
    for agent, by_label in curves.items():
        for label, c in by_label.items():
            lines.append(f"| {agent} | {label} | " + " | ".join(f"{v:.2f}" for v in c) + " |")
    return "\n".join(lines)


#: the recognisers drawn beside the informed observer in ``--plot``
PLOTTED = (("default", "the default (critic, no map)"), ("cost_fmm", "fast-marching baseline (map)"),
           ("heading", "floor: goal headed at"))


def plot_beside(results: dict, matrix_dir: Optional[Path], out: Path) -> Path:
    """A PNG of accuracy against the fraction of the drive seen, one panel per agent, mean over
    the maps: the informed observer beside :data:`PLOTTED` of the matrix's per-agent ``sweep.json`` in
    ``matrix_dir`` (the same trials, full observability)."""
    from gr_drl_ros.evaluation.plots import _pyplot

    plt = _pyplot()
    fig, axes = plt.subplots(1, len(results), figsize=(3.6 * len(results), 3.4), sharey=True, squeeze=False)
    x = 100 * np.asarray(FRACTIONS)
    styles = {"1/k": ("k-", "an observer that knows the robot: 1/k", 2.2),
              "shortest drive": ("k--", "the same, naming the shortest drive", 1.4)}
    styles.update({rec: (st, label, 1.5) for (rec, label), st in zip(PLOTTED, ("C0-", "C1--", "C2:"))})
    for ax, (agent, curves) in zip(axes[0], fraction_curves(results, matrix_dir).items()):
        for key, c in curves.items():
            style, label, lw = styles[key]
            ax.plot(x, c, style, lw=lw, label=label)
        ax.set_title(f"{agent.split('/')[-1]} ({len(results[agent])} maps)", fontsize=9)
        ax.set_xlabel("% of the drive seen")
        ax.set_ylim(0, 1.02)
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("accuracy (a tie is not right)")
    axes[0][0].legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="evaluate bound", description=__doc__.splitlines()[0])
    ap.add_argument("--agent", action="append", default=None, metavar="SPEC",
                    help="observed robot, an agent of the zoo (repeatable; default: planner)")
    ap.add_argument("--world", default=",".join(EVAL_MAPS), help="comma-separated maps (default: the eval_* maps)")
    ap.add_argument("--trials", type=int, default=20, help="trials per map (the matrix's 20)")
    ap.add_argument("--seed", type=int, default=0, help="seed of trial 0 (the matrix's 0)")
    ap.add_argument("--max-steps", type=int, default=500)
    ap.add_argument("--tol-xy", type=float, default=0.0, help="metres within which two positions look the same")
    ap.add_argument("--tol-yaw", type=float, default=0.0, help="radians within which two headings look the same")
    ap.add_argument("--tol-cmd", type=float, default=0.0, help="m/s and rad/s within which two commands look the same")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1, help="rollout processes")
    ap.add_argument("--model", default=None, help="the checkpoint the agent 'self' drives with (default: shipped)")
    ap.add_argument("--matrix", type=Path, default=None,
                    help="a matrix.json of the same trials (evaluate sweep --agent ...): print the informed observer beside "
                    "its default recogniser and fast-marching baseline")
    ap.add_argument("--plot", type=Path, default=None,
                    help="write a PNG of accuracy against the fraction of the drive seen here (with --matrix: "
                    "beside the matrix's recognisers)")
    ap.add_argument("--json", type=Path, default=None, help="also write the results as JSON here")
    return ap


def main(argv: Optional[list[str]] = None) -> int:
    args = build_parser().parse_args(argv)
    from gr_drl_ros import paths
    from gr_drl_ros.evaluation.agents import ZooAgent
    from sim_bridge.world_config import WorldConfigError, load_world

    tols = (args.tol_xy, args.tol_yaw, args.tol_cmd)
    matrix = None
    if args.matrix is not None:
        try:
            matrix = json.loads(args.matrix.read_text())
            matrix["cells"]
        except (OSError, ValueError, KeyError, TypeError) as e:
            print(f"evaluate bound: --matrix {args.matrix}: not a matrix.json ({e})", file=sys.stderr)
            return 2
    if args.trials < 1 or min(tols) < 0 or not all(math.isfinite(x) for x in tols):
        print("evaluate bound: --trials must be >= 1 and the tolerances finite numbers >= 0", file=sys.stderr)
        return 2
    model = str(paths.resolve(args.model or paths.default_model()))
    try:
        agents = [ZooAgent(spec, model) for spec in (args.agent or ["planner"])]
        for a in agents:
            a.identity()
        worlds = [load_world(n) for n in args.world.split(",") if n]
    except (ValueError, FileNotFoundError, WorldConfigError) as e:
        print(f"evaluate bound: {e}", file=sys.stderr)
        return 2
    from tqdm import tqdm

    total = sum(args.trials * len(w.goals) for w in worlds) * len(agents)
    results: dict = {}
    t0 = time.perf_counter()
    with tqdm(total=total, desc="rollouts (every trial towards every goal)", file=sys.stderr) as bar:
        for a in agents:
            results[a.spec] = {w.name: world_bound(w, a, args.trials, args.seed, args.max_steps, args.workers,
                                                   tols, bar.update) for w in worlds}
    print(f"the informed observer: {args.trials} trials per map from seed {args.seed}, tolerances "
          f"xy {args.tol_xy:g} m, yaw {args.tol_yaw:g} rad, cmd {args.tol_cmd:g}; {time.perf_counter() - t0:.0f} s")
    print(render(results))
    if matrix is not None:
        print()
        print(f"beside {args.matrix} (the same trials; mean over the maps):")
        print(render_beside(results, matrix))
        print()
        print("accuracy against the fraction of each drive seen (mean over the maps):")
        print(render_fractions(fraction_curves(results, args.matrix.parent)))
    if args.plot is not None:
        print(f"wrote {plot_beside(results, args.matrix.parent if args.matrix else None, args.plot)}")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"args": {k: str(v) for k, v in vars(args).items()}, "results": results},
                                        indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
