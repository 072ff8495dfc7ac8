"""``evaluate``: offline evaluation of the recognisers (paper section 5, design section 5).

    evaluate sweep [--trials 100] [--world test_map --world test_map_dynamic] [--goals X,Y;X,Y;...]
                   [--conditions all|observability|noise|NAME,...] [--recognizers maxutil,advantage,likelihood,cost]
                   [--model PT] [--out docs/results] [--cache out/eval_cache] [--workers N]
    evaluate report SWEEP_JSON [--out DIR] [--no-plots]   tables, summary and plots again from a sweep's JSON
    evaluate bag BAG ...        offline recognition of a recorded bag (:mod:`gr_drl_ros.evaluation.bag`)
    evaluate calibrate BAG ...  fit the temperature to recorded bags (:mod:`gr_drl_ros.evaluation.calibrate`)

The sweep:

1. **Trajectories** (:mod:`gr_drl_ros.evaluation.trajectories`): per world, ``--trials`` seeded trials
   (start from the start region, true goal from a balanced seeded draw over the goal set)
   driven by the navigator policy in the world, produced once and cached.
2. **Conditions**: observability 5/10/30/50/100 % by sampling rate and by sensor failure
   (exactly that fraction delivered per trial, outages contiguous); Gaussian, Laplace and
   Poisson noise at 10/50/80 dB on pose, scan and commands, at full and 50 % (sampling)
   observability (:mod:`gr_drl_ros.core.filters`). Each (condition, trial) has its own filter
   seed, shared by every recogniser, so all recognisers see the same observations.
3. **Recognisers** on the same filtered observations: GR_DRL with the ``maxutil`` (paper),
   ``advantage`` and ``likelihood`` measures (:mod:`gr_drl_ros.core.recognizer`, offline batched
   path, identical to the online ``update()``), and the cost-based baseline
   (:mod:`gr_drl_ros.core.baselines`).
4. **Temperatures**: a posterior's temperature changes no argmax, only calibration. Each
   recogniser's temperature is fitted on separate tuning trials (other seeds, clean, full
   observability, every world of the sweep) by minimising the online log loss over a
   log-spaced grid, then frozen for the sweep; ``--temperature NAME=T`` fixes one instead.
5. **Metrics** (:mod:`gr_drl_ros.core.metrics`) per (world, condition, recogniser), written to
   ``<out>/sweep.json`` with the command, model, trajectories and tuned temperatures;
   tables shaped like the paper's Tables 1-4 (with its numbers beside ours) in
   ``<out>/tables.md``, the headline tables in ``<out>/summary.md``; plots in ``<out>/*.png``.

Work is spread over every core (one process per core, one torch thread each) with a progress
bar. No rclpy.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import multiprocessing as mp
import os
import re
import shlex
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Optional, Sequence

import numpy as np

log = logging.getLogger(__name__)

GRDRL_MEASURES = ("maxutil", "advantage", "likelihood")
#: cost-based baselines and their planner: "cost" on Masters and Sardina's 8-connected grid,
#: "cost_fmm" on the fast-marching (direction-free) distance
COST_PLANNERS = {"cost": "dijkstra8", "cost_fmm": "fmm"}
RECOGNIZERS = GRDRL_MEASURES + tuple(COST_PLANNERS)
OBSERVABILITIES = (0.05, 0.1, 0.3, 0.5, 1.0)
SNRS_DB = (10.0, 50.0, 80.0)
NOISES = ("gaussian", "laplace", "poisson")
#: tuning trials use seeds from here (the sweep's trials use --seed .. --seed + trials - 1)
TUNE_SEED0 = 500_000
#: temperature grids (units of each measure's running score; metres for the cost baseline)
T_GRID = {"maxutil": np.logspace(-2, 6, 41), "advantage": np.logspace(-3, 6, 46),
          "likelihood": np.logspace(-2, 5, 36), "cost": np.logspace(-2, 2, 33),
          "cost_fmm": np.logspace(-2, 2, 33)}
#: trials whose posterior curves are kept for the plots (indices into the sweep's trials)
CURVE_TRIALS = 4


# ---- conditions ------------------------------------------------------------------------------


@dataclass(frozen=True)
class Condition:
    """One observation condition of the sweep."""

    name: str
    mode: str = "sampling"  #: ``sampling`` or ``failure``
    observability: float = 1.0
    noise: str = "none"
    snr_db: float = 50.0
    channels: tuple = ("pose", "scan", "cmd")  #: which observation channels get the noise

    def filter_config(self, seed: int):
        from gr_drl_ros.core.filters import FilterConfig

        return FilterConfig(observability=self.observability, mode=self.mode, noise=self.noise,
                            snr_db=self.snr_db, seed=seed, channels=tuple(self.channels))

    @property
    def key(self) -> tuple:
        """Conditions with equal keys deliver identical observations (computed once)."""
        if self.observability >= 1.0 and self.noise == "none":
            return ("clean",)
        return (self.mode, self.observability, self.noise, self.snr_db if self.noise != "none" else None,
                tuple(self.channels))


def _pct(p: float) -> str:
    return f"{int(round(p * 100))}"


def standard_conditions() -> list[Condition]:
    """The paper's conditions: observability by sampling and by failure, then noise."""
    out = [Condition(f"{m}-{_pct(p)}", m, p) for m in ("sampling", "failure") for p in OBSERVABILITIES]
    out += [Condition(f"{n}-{int(s)}db-{_pct(p)}", "sampling", p, n, s)
            for n in NOISES for p in (1.0, 0.5) for s in SNRS_DB]
    return out


_OBS_RE = re.compile(r"^(sampling|failure)-(\d+)$")
_NOISE_RE = re.compile(r"^(gaussian|laplace|poisson)-(-?\d+(?:\.\d+)?)db-(\d+)(?:-((?:pose|scan|cmd)(?:\+(?:pose|scan|cmd))*))?$")


def condition_from_name(name: str) -> Condition:
    """A condition from its name: ``sampling-P``, ``failure-P`` or ``NOISE-Sdb-P`` with an
    optional ``-CHANNELS`` suffix (``pose``, ``scan``, ``cmd`` joined by ``+``; default all),
    P in percent (1..100), e.g. ``gaussian-10db-100-scan``.

    Raises:
        ValueError: a name of another shape or a percentage outside 1..100.
    """
    m = _OBS_RE.match(name)
    if m:
        p = int(m.group(2))
        if 1 <= p <= 100:
            return Condition(name, m.group(1), p / 100.0)
    m = _NOISE_RE.match(name)
    if m:
        p = int(m.group(3))
        if 1 <= p <= 100:
            ch = tuple(m.group(4).split("+")) if m.group(4) else ("pose", "scan", "cmd")
            return Condition(name, "sampling", p / 100.0, m.group(1), float(m.group(2)), ch)
    std = ", ".join(c.name for c in standard_conditions())
    raise ValueError(f"unknown condition '{name}' (known: all, observability, noise, {std}, or any "
                     "sampling-P, failure-P, NOISE-Sdb-P[-pose+scan+cmd] with P in 1..100)")


def parse_conditions(spec: str) -> list[Condition]:
    """``all``, ``observability``, ``noise`` or a comma list of condition names
    (``sampling-50``, ``failure-10``, ``gaussian-10db-100``, ``laplace-20db-50-scan`` ...).

    Raises:
        ValueError: an unknown name (the message lists the known ones).
    """
    std = standard_conditions()
    out: list[Condition] = []
    for tok in [t.strip() for t in spec.split(",") if t.strip()]:
        if tok == "all":
            out += std
        elif tok == "observability":
            out += [c for c in std if c.noise == "none"]
        elif tok == "noise":
            out += [c for c in std if c.noise != "none"]
        else:
            out.append(condition_from_name(tok))
    seen, uniq = set(), []
    for c in out:
        if c.name not in seen:
            seen.add(c.name)
            uniq.append(c)
    if not uniq:
        raise ValueError(f"no conditions in '{spec}'")
    return uniq


def parse_goals(spec: str):
    """``x,y;x,y;...`` (named G1..Gn) or ``name:x,y;...`` -> a tuple of world goals.

    Raises:
        ValueError: naming the bad entry.
    """
    from sim_bridge.world_config import Goal

    goals = []
    for i, tok in enumerate([t.strip() for t in spec.split(";") if t.strip()]):
        name, _, xy = tok.rpartition(":")
        try:
            x, y = (float(v) for v in xy.split(","))
        except ValueError:
            raise ValueError(f"goal {i + 1} '{tok}': expected x,y or name:x,y") from None
        if not (math.isfinite(x) and math.isfinite(y)):
            raise ValueError(f"goal {i + 1} '{tok}': coordinates must be finite")
        goals.append(Goal(name or f"G{i + 1}", x, y))
    if not goals:
        raise ValueError(f"no goals in '{spec}'")
    return tuple(goals)


def _filter_seed(trial_seed: int, cond_index: int) -> int:
    return (int(trial_seed) * 1009 + cond_index * 7919 + 17) % (2**31 - 1)


# ---- jobs (run in the worker processes) -------------------------------------------------------

_S: dict = {}


def _setup(setup: dict) -> tuple:
    """The worker's cached trajectory set, policy and cost recogniser for a job's setup."""
    from gr_drl_ros.core.baselines import CostConfig, CostRecognizer
    from gr_drl_ros.evaluation.trajectories import TrajectorySet, _policy
    from sim_bridge.world_config import load_world

    tkey = ("traj", setup["traj"])
    if tkey not in _S:
        _S[tkey] = TrajectorySet.load(Path(setup["traj"]))
    costs = {}
    for name, c in setup["cost"].items():
        c = dict(c)
        temperature = c.pop("temperature")
        ckey = ("cost", setup["world"], json.dumps(setup["goals"]), json.dumps(c, sort_keys=True))
        if ckey not in _S:
            _S[ckey] = CostRecognizer(load_world(setup["world"]), np.asarray(setup["goals"]), CostConfig(**c))
        _S[ckey].config = _replace(_S[ckey].config, temperature=temperature)
        costs[name] = _S[ckey]
    return _S[tkey], _policy(setup["model"]), costs


def trial_posteriors(ts, i: int, cond: Condition, cond_index: int, policy, cost_rec, rec_cfgs: dict,
                     recognizers: Sequence[str], scores_cache: Optional[dict] = None) -> dict:
    """What each recogniser says over trial i under a condition (``cost_rec``: the cost
    recognisers by name).

    Returns:
        ``{recogniser: (times (K,), posteriors (K, G))}`` over the K delivered updates,
        ``"_mask"``: the delivery mask (T,), and ``"_running"``: ``{measure: (T, G) running
        scores}`` / ``"_delta"``: ``{cost recogniser: (K, G) cost differences}``, for
        temperature tuning.
    """
    from gr_drl_ros.core.filters import filter_arrays
    from gr_drl_ros.core.recognizer import posteriors_from_scores, score_batch

    tr = ts.trial(i)
    fcfg = cond.filter_config(_filter_seed(tr["seed"], cond_index))
    mask, noisy = filter_arrays(tr["pose"], tr["ranges"], tr["prev_cmd"], tr["cmd"], fcfg,
                                exact=cond.mode == "failure")
    out: dict = {"_mask": mask, "_running": {}}
    times = tr["t"][mask]
    for name in recognizers:
        if name in COST_PLANNERS:
            delta = cost_rec[name].cost_differences(noisy["poses"][mask])
            out.setdefault("_delta", {})[name] = delta
            out[name] = (times, cost_rec[name].posterior_from_deltas(delta))
            continue
        rc = rec_cfgs[name]
        key = (i, name)
        if cond.noise == "none" and scores_cache is not None and key in scores_cache:
            sc = scores_cache[key]
        else:
            sc = score_batch(policy, noisy["ranges"], noisy["poses"], noisy["prev_cmds"], noisy["cmds"],
                             ts.goals, rc.measure, rc.sigma, rc.critic_head, rc.denoise)
            if cond.noise == "none" and scores_cache is not None:
                scores_cache[key] = sc
        running, post = posteriors_from_scores(sc, rc, mask)
        out["_running"][name] = running
        out[name] = (times, post[mask])
    return out


def _rec_cfgs(setup: dict) -> dict:
    from gr_drl_ros.core.recognizer import RecognizerConfig

    return {m: RecognizerConfig(**c) for m, c in setup["rec_cfgs"].items()}


def _condition_job(job: tuple) -> tuple:
    setup, cond, cond_index, recognizers, keep_curves = job
    from gr_drl_ros.core.metrics import Trace, summarise

    ts, policy, cost_rec = _setup(setup)
    cache = _S.setdefault(("scores", setup["traj"]), {})
    rec_cfgs = _rec_cfgs(setup)
    traces: dict = {r: [] for r in recognizers}
    curves: dict = {}
    for i in range(len(ts)):
        res = trial_posteriors(ts, i, cond, cond_index, policy, cost_rec, rec_cfgs, recognizers, cache)
        for r in recognizers:
            t, p = res[r]
            traces[r].append(Trace(t, p, int(ts.true_goal[i]), ts.duration(i)))
        if keep_curves and i < CURVE_TRIALS:
            curves[i] = {r: {"t": res[r][0].tolist(), "p": np.round(res[r][1], 5).tolist()} for r in recognizers}
            curves[i]["_truth"] = {"goal": int(ts.true_goal[i]), "event": ts.trial(i)["event"]}
    summaries = {r: summarise(traces[r]) for r in recognizers}
    return setup["key"], cond.name, summaries, curves


def _tune_job(job: tuple) -> dict:
    """Summed online log loss over the temperature grid of each recogniser, one condition."""
    setup, cond, cond_index, recognizers = job
    from gr_drl_ros.core.metrics import FRACTIONS, log_loss
    from gr_drl_ros.core.recognizer import softmax_posterior

    ts, policy, cost_rec = _setup(setup)
    rec_cfgs = _rec_cfgs(setup)
    sums = {r: np.zeros(len(T_GRID[r])) for r in recognizers}
    n = 0
    for i in range(len(ts)):
        res = trial_posteriors(ts, i, cond, cond_index, policy, cost_rec, rec_cfgs, recognizers)
        t_all, dur, y = ts.trial(i)["t"], ts.duration(i), int(ts.true_goal[i])
        mask = res["_mask"]
        t_del = t_all[mask]
        idx_all = np.array([np.searchsorted(t_all, f * dur + 1e-9, "right") - 1 for f in FRACTIONS]).clip(0)
        idx_del = np.array([np.searchsorted(t_del, f * dur + 1e-9, "right") - 1 for f in FRACTIONS])
        ys = [y] * len(FRACTIONS)
        for r in recognizers:
            G = ts.goals.shape[0]
            for k, T in enumerate(T_GRID[r]):
                if r in COST_PLANNERS:
                    p = np.full((len(FRACTIONS), G), 1.0 / G)
                    ok = idx_del >= 0
                    if ok.any():
                        p[ok] = cost_rec[r].posterior_from_deltas(res["_delta"][r][idx_del[ok]], float(T))
                else:
                    # running scores carry over undelivered steps (zero = the prior before any)
                    p = softmax_posterior(res["_running"][r][idx_all], float(T), np.full(G, -math.log(G)))
                sums[r][k] += log_loss(p, ys) * len(ys)
        n += len(FRACTIONS)
    return {"sums": {r: v.tolist() for r, v in sums.items()}, "n": n}


def _replace(obj, **kw):
    from dataclasses import replace

    return replace(obj, **kw)


#: conditions whose tuning trials fit the temperatures, mixed like the standard sweep (2 of 9
#: at 10 dB, as 6 of its 28 are): clean, sparse, outages, mild and heavy noise of each kind
TUNE_CONDITIONS = ("sampling-100", "sampling-30", "sampling-5", "failure-10", "failure-50",
                   "gaussian-50db-50", "laplace-80db-100", "gaussian-10db-100", "poisson-10db-50")


def tune_temperatures(pool, setups: Sequence[dict], recognizers: Sequence[str], progress=None) -> dict:
    """Fit each recogniser's temperature on the tuning trials.

    The objective is the online log loss (``-log p(true)`` at the fractions
    :data:`gr_drl_ros.core.metrics.FRACTIONS` of each trajectory) averaged over the tuning trials
    of every world under :data:`TUNE_CONDITIONS`; the temperature changes no argmax.

    Returns:
        ``{recogniser: {"temperature": T, "log_loss_online": value, "grid": [[T, loss], ...]}}``.
    """
    std = {c.name: (i, c) for i, c in enumerate(standard_conditions())}
    jobs = [(s, std[name][1], 1000 + std[name][0], tuple(recognizers)) for s in setups for name in TUNE_CONDITIONS]
    it = pool.imap_unordered(_tune_job, jobs) if pool is not None else map(_tune_job, jobs)
    sums = {r: np.zeros(len(T_GRID[r])) for r in recognizers}
    n = 0
    for res in it:
        for r in recognizers:
            sums[r] += np.asarray(res["sums"][r])
        n += res["n"]
        if progress:
            progress(1)
    out = {}
    for r in recognizers:
        loss = sums[r] / max(n, 1)
        k = int(np.argmin(loss))
        out[r] = {"temperature": float(T_GRID[r][k]), "log_loss_online": float(loss[k]),
                  "grid": [[float(T), float(v)] for T, v in zip(T_GRID[r], loss)]}
    return out


# ---- the sweep --------------------------------------------------------------------------------


def _world_label(cfg) -> str:
    return "dynamic" if cfg.moving.count > 0 else "static"


def run_sweep(args: argparse.Namespace, argv: Sequence[str]) -> int:
    from tqdm import tqdm

    from gr_drl_ros import paths
    from gr_drl_ros.core.baselines import CostConfig
    from gr_drl_ros.core.recognizer import FLOORED_MEASURES, RecognizerConfig
    from gr_drl_ros.core.td3 import load_policy
    from gr_drl_ros.evaluation.trajectories import init_worker, load_or_generate
    from sim_bridge.world_config import load_world

    t0 = time.time()
    model = str(paths.resolve(args.model)) if args.model else paths.default_model()
    load_policy(model)  # fail early and clearly on a bad model
    agent = str(paths.resolve(args.agent_model)) if args.agent_model else model
    if agent != model:
        load_policy(agent)
    extra = {k: v for k, v in (("critic_head", args.critic_head), ("scan_denoise", args.scan_denoise)) if v}
    RecognizerConfig(**extra, score_floor=args.score_floor)  # refuses bad settings before any work
    conditions = parse_conditions(args.conditions)
    recognizers = [r.strip() for r in args.recognizers.split(",") if r.strip()]
    bad = [r for r in recognizers if r not in RECOGNIZERS]
    if bad or not recognizers:
        raise ValueError(f"unknown recogniser '{bad[0] if bad else ''}' (known: {', '.join(RECOGNIZERS)})")
    worlds = args.world or ["test_map", "test_map_dynamic"]
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    cache = Path(args.cache)
    workers = max(1, args.workers or os.cpu_count() or 1)
    fixed_T = {}
    for tok in args.temperature or []:
        name, _, val = tok.partition("=")
        if name not in RECOGNIZERS:
            raise ValueError(f"--temperature {tok}: unknown recogniser '{name}'")
        try:
            fixed_T[name] = float(val)
        except ValueError:
            raise ValueError(f"--temperature {tok}: '{val}' is not a number") from None
        if not (math.isfinite(fixed_T[name]) and fixed_T[name] > 0):
            raise ValueError(f"--temperature {tok}: must be a finite number > 0")

    cfgs, goals, labels = {}, {}, {}
    for w in worlds:
        cfg = load_world(w)
        g = parse_goals(args.goals) if args.goals else cfg.goals
        if not g:
            raise ValueError(f"world '{cfg.name}' lists no goals; pass --goals")
        if cfg.name in cfgs:
            raise ValueError(f"world '{cfg.name}' given twice")
        cfgs[cfg.name], goals[cfg.name], labels[cfg.name] = cfg, g, _world_label(cfg)

    pool = mp.get_context("spawn").Pool(workers, initializer=init_worker) if workers > 1 else None
    try:
        # 1. trajectories (sweep and tuning sets), cached
        traj_paths, tune_paths, nav = {}, {}, {}
        for key, cfg in cfgs.items():
            # the observed agent drives the sweep's trials; the temperatures are tuned on drives
            # of the recogniser's own model (an observer with no data of another agent) unless
            # --tune-on agent (an observer with a few recorded runs of the agent it watches)
            tuner = agent if args.tune_on == "agent" else model
            for kind, n, seed0, driver in (("sweep", args.trials, args.seed, agent),
                                           ("tune", args.tune_trials, TUNE_SEED0 + args.seed, tuner)):
                if n <= 0:
                    continue
                with tqdm(total=n, desc=f"trajectories {key} ({kind})", unit="trial", file=sys.stderr,
                          disable=args.quiet) as bar:
                    ts, p, hit = load_or_generate(cfg, goals[key], driver, n, cache, seed0, args.max_steps,
                                                  workers, progress=bar.update, pool=pool)
                    if hit:
                        bar.update(n - bar.n)
                if kind == "sweep":
                    traj_paths[key] = str(p)
                    nav[key] = {"events": ts.event_counts(), "cache": str(p), "from_cache": hit,
                                "mean_duration_s": round(float(np.mean([ts.duration(i) for i in range(len(ts))])), 2)}
                else:
                    tune_paths[key] = str(p)

        def setup(key: str, traj: str, temps: dict) -> dict:
            rc = {m: asdict(RecognizerConfig(measure=m, temperature=temps.get(m, 1.0), **extra,
                                             score_floor=args.score_floor if m in FLOORED_MEASURES else 0.0))
                  for m in GRDRL_MEASURES if m in recognizers}
            return {"key": key, "traj": traj, "world": cfgs[key].source, "model": model,
                    "goals": [(g.x, g.y) for g in goals[key]], "rec_cfgs": rc,
                    "cost": {c: asdict(CostConfig(temperature=temps.get(c, CostConfig().temperature), planner=pl))
                             for c, pl in COST_PLANNERS.items() if c in recognizers}}

        # 2. temperatures on the tuning trials
        tuned = {}
        need = [r for r in recognizers if r not in fixed_T]
        if need and tune_paths:
            with tqdm(total=len(tune_paths) * len(TUNE_CONDITIONS), desc="temperatures", unit="cond",
                      file=sys.stderr, disable=args.quiet) as bar:
                tuned = tune_temperatures(pool, [setup(k, p, {}) for k, p in tune_paths.items()], need, bar.update)
        temps = {r: fixed_T.get(r, tuned.get(r, {}).get("temperature", 1.0)) for r in recognizers}

        # 3. conditions x worlds
        jobs = []
        for key in cfgs:
            s = setup(key, traj_paths[key], temps)
            curves_taken = False
            for ci, c in enumerate(conditions):
                keep = c.key == ("clean",) and not curves_taken
                curves_taken = curves_taken or keep
                jobs.append((s, c, ci, tuple(recognizers), keep))
        results: dict = {k: {} for k in cfgs}
        curves: dict = {}
        it = pool.imap_unordered(_condition_job, jobs) if pool is not None else map(_condition_job, jobs)
        with tqdm(total=len(jobs), desc="conditions", unit="cond", file=sys.stderr, disable=args.quiet) as bar:
            for key, cname, summ, cv in it:
                results[key][cname] = summ
                if cv:
                    curves[key] = cv
                bar.update(1)
    finally:
        if pool is not None:
            pool.close()
            pool.join()
        _S.clear()

    order = [c.name for c in conditions]
    results = {k: {c: v[c] for c in order if c in v} for k, v in results.items()}
    from gr_drl_ros.evaluation.trajectories import _file_digest

    rec_doc = {}
    for r in recognizers:
        s = setup(next(iter(cfgs)), "", temps)
        rec_doc[r] = {"kind": "gr_drl", **s["rec_cfgs"][r]} if r in GRDRL_MEASURES else {"kind": "cost", **s["cost"][r]}
    doc = {
        "command": "evaluate " + " ".join(shlex.quote(a) for a in argv),
        "created": time.strftime("%Y-%m-%d %H:%M:%S %Z"),
        "wall_time_s": round(time.time() - t0, 1),
        "model": {"path": model, "mtime": time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(os.path.getmtime(model))),
                  "sha256": _file_digest(model)},
        "agent_model": None if agent == model else {"path": agent, "sha256": _file_digest(agent)},
        "trials": args.trials, "seed": args.seed, "max_steps": args.max_steps,
        "worlds": {k: {"label": labels[k], "source": cfgs[k].source, "goals": [[g.name, g.x, g.y] for g in goals[k]],
                       "navigation": nav[k]} for k in cfgs},
        "conditions": [asdict(c) for c in conditions],
        "recognizers": rec_doc,
        "temperature_tuning": {"trials_per_world": args.tune_trials, "seed0": TUNE_SEED0 + args.seed,
                               "conditions": list(TUNE_CONDITIONS),
                               "driven_by": args.tune_on,
                               "objective": "online log loss (posterior at 10%..100% of each trajectory)",
                               "result": tuned, "fixed": fixed_T},
        "results": results,
        "curves": curves,
    }
    (out / "sweep.json").write_text(json.dumps(doc, indent=1))
    write_reports(doc, out, not args.no_plots, wrote=[out / "sweep.json"])
    print(f"wall time {doc['wall_time_s']} s")
    return 0


# ---- the paper's numbers, tables, plots -------------------------------------------------------

#: Fang et al. 2023, Tables 1-2: (acc, prec, rec, f1), each (dynamic, static). The paper's
#: "prec" column is its top-1 accuracy (design section 5); "acc" is one-vs-rest.
PAPER_T12 = {
    "sampling-5": ((.90, .94), (.74, .86), (.74, .86), (.74, .86)),
    "sampling-10": ((.92, .96), (.79, .89), (.79, .89), (.79, .89)),
    "sampling-30": ((.92, .96), (.79, .89), (.79, .89), (.79, .89)),
    "sampling-50": ((.92, .96), (.79, .89), (.79, .89), (.79, .89)),
    "sampling-100": ((.94, .96), (.84, .89), (.84, .89), (.84, .89)),
    "failure-5": ((.82, .83), (.56, .58), (.58, .60), (.57, .59)),
    "failure-10": ((.86, .89), (.66, .72), (.66, .72), (.66, .72)),
    "failure-30": ((.87, .90), (.68, .76), (.68, .76), (.68, .76)),
    "failure-50": ((.87, .90), (.68, .76), (.68, .76), (.68, .76)),
    "failure-100": ((.92, .96), (.79, .89), (.79, .89), (.79, .89)),
}
_T2 = {  # (acc D, acc S, prec D, prec S); rec and f1 equal prec in the paper's Table 2
    "gaussian-10db-100": (.92, .96, .81, .90), "gaussian-50db-100": (.93, .97, .82, .93),
    "gaussian-80db-100": (.93, .97, .82, .93), "gaussian-10db-50": (.88, .92, .69, .80),
    "gaussian-50db-50": (.92, .97, .81, .92), "gaussian-80db-50": (.92, .97, .81, .93),
    "laplace-10db-100": (.83, .92, .57, .80), "laplace-50db-100": (.84, .94, .60, .84),
    "laplace-80db-100": (.86, .96, .64, .90), "laplace-10db-50": (.78, .88, .46, .71),
    "laplace-50db-50": (.82, .91, .54, .77), "laplace-80db-50": (.84, .94, .59, .84),
    "poisson-10db-100": (.86, .95, .64, .87), "poisson-50db-100": (.93, .96, .82, .90),
    "poisson-80db-100": (.94, .97, .84, .93), "poisson-10db-50": (.61, .60, .02, .00),
    "poisson-50db-50": (.92, .60, .81, .00), "poisson-80db-50": (.93, .95, .82, .87),
}
for _k, (_ad, _as, _pd, _ps) in _T2.items():
    PAPER_T12[_k] = ((_ad, _as), (_pd, _ps), (_pd, _ps), (_pd, _ps))
#: Tables 3-4: recognition time in seconds (dynamic, static)
PAPER_TIME = {
    "sampling-5": (10.68, 10.17), "sampling-10": (10.55, 9.90), "sampling-30": (10.54, 9.73),
    "sampling-50": (10.53, 9.67), "sampling-100": (10.51, 9.66),
    "gaussian-10db-100": (11.00, 10.30), "gaussian-50db-100": (10.86, 10.12), "gaussian-80db-100": (10.63, 10.00),
    "gaussian-10db-50": (11.18, 10.83), "gaussian-50db-50": (11.17, 10.72), "gaussian-80db-50": (11.07, 10.72),
}
_LABEL = {"maxutil": "GR_DRL maxutil (paper)", "advantage": "GR_DRL advantage", "likelihood": "GR_DRL likelihood",
          "cost": "cost-based, 8-conn. Dijkstra (Masters & Sardina)", "cost_fmm": "cost-based, fast marching"}


def _f(x, nd: int = 2) -> str:
    return "–" if x is None or (isinstance(x, float) and not math.isfinite(x)) else f"{x:.{nd}f}"


def _columns(doc: dict) -> list[tuple[str, int]]:
    """(world key, paper column index: 0 dynamic, 1 static) in the order dynamic, static."""
    ws = doc["worlds"]
    order = sorted(ws, key=lambda k: 0 if ws[k]["label"] == "dynamic" else 1)
    return [(k, 0 if ws[k]["label"] == "dynamic" else 1) for k in order]


def _cell(doc: dict, world: str, cond: str, rec: str) -> Optional[dict]:
    return doc["results"].get(world, {}).get(cond, {}).get(rec)


def _rt(r: Optional[dict]) -> Optional[float]:
    return None if r is None else r["recognition_time_s"]["mean"]


def _agent_note(doc: dict) -> str:
    a = doc.get("agent_model")
    return f" The observed agent is another model: `{a['path']}` (sha256 {a['sha256'][:12]})." if a else ""


def render_tables(doc: dict) -> str:
    """Markdown tables shaped like the paper's Tables 1-4 (paper / ours), one set per recogniser,
    then a side-by-side comparison of the recognisers."""
    cols = _columns(doc)
    recs = list(doc["recognizers"])
    conds = [c["name"] for c in doc["conditions"]]
    wlab = " / ".join(f"{doc['worlds'][k]['label']} = `{k}`" for k, _ in cols)
    L = [f"# Sweep tables\n", f"Command: `{doc['command']}`  ", f"Model: `{doc['model']['path']}` "
         f"(mtime {doc['model']['mtime']}, sha256 {doc['model']['sha256'][:12]}), {doc['trials']} trials per world "
         f"({wlab}).{_agent_note(doc)} Cells read **paper / ours**; the paper's numbers are for its own map and model. "
         "\"acc\" is one-vs-rest accuracy (= 1 - 2(1 - top-1)/G), \"top-1\" is our top-1 accuracy "
         "(the paper's \"prec\" column is its top-1, see design section 5); prec/rec/F1 are macro averages.\n"]
    hdr_w = " | ".join(f"{m} {doc['worlds'][k]['label'][0].upper()}" for m in ("acc", "top-1 (paper prec)", "prec", "rec", "F1")
                       for k, _ in cols)
    for rec in recs:
        L.append(f"\n## {_LABEL.get(rec, rec)} (T = {_f(doc['recognizers'][rec]['temperature'], 4)})\n")
        for title, sel in (("Table 1: partial observability", lambda c: not any(n in c for n in NOISES)),
                           ("Table 2: noise", lambda c: any(n in c for n in NOISES))):
            rows = [c for c in conds if sel(c)]
            if not rows:
                continue
            L.append(f"\n### {title}\n\n| condition | {hdr_w} |\n|---|" + "---|" * (5 * len(cols)))
            for c in rows:
                pp = PAPER_T12.get(c)
                cells = []
                for mi, m in enumerate(("acc_ovr", "top1", "precision", "recall", "f1")):
                    pi = {0: 0, 1: 1, 2: 1, 3: 2, 4: 3}[mi]  # paper's acc, prec (= top-1), prec, rec, f1
                    for k, j in cols:
                        r = _cell(doc, k, c, rec)
                        ours = None if r is None else r[m]
                        paper = None if pp is None else pp[pi][j]
                        cells.append(f"{_f(paper)} / **{_f(ours)}**" if paper is not None else f"**{_f(ours)}**")
                L.append(f"| {c} | " + " | ".join(cells) + " |")
        for title, sel in (("Table 3: recognition time, sampling", lambda c: c.startswith("sampling")),
                           ("Table 4: recognition time, Gaussian noise", lambda c: c.startswith("gaussian"))):
            rows = [c for c in conds if sel(c)]
            if not rows:
                continue
            h = " | ".join(f"{m} {doc['worlds'][k]['label'][0].upper()}" for m in ("acc", "time (s)", "fraction", "recognised")
                           for k, _ in cols)
            L.append(f"\n### {title}\n\n| condition | {h} |\n|---|" + "---|" * (4 * len(cols)))
            for c in rows:
                cells = []
                for k, j in cols:
                    r = _cell(doc, k, c, rec)
                    pa = PAPER_T12.get(c)
                    cells.append((f"{_f(pa[0][j])} / " if pa else "") + f"**{_f(None if r is None else r['acc_ovr'])}**")
                for k, j in cols:
                    r = _cell(doc, k, c, rec)
                    pt = PAPER_TIME.get(c)
                    cells.append((f"{_f(pt[j])} / " if pt else "") + f"**{_f(_rt(r))}**")
                for k, j in cols:
                    r = _cell(doc, k, c, rec)
                    cells.append(f"**{_f(None if r is None else r['recognition_fraction']['mean'])}**")
                for k, j in cols:
                    r = _cell(doc, k, c, rec)
                    cells.append(_f(None if r is None else r["recognition_time_s"]["rate"]))
                L.append(f"| {c} | " + " | ".join(cells) + " |")
    # side by side
    L.append("\n## Recognisers side by side\n\ntop-1 final / online accuracy (mean over 10%..100% of the trajectory) / "
             "recognition time s (fraction) / convergence fraction / online log loss / online Brier\n")
    for k, _ in cols:
        L.append(f"\n### {k} ({doc['worlds'][k]['label']})\n\n| condition | " + " | ".join(_LABEL.get(r, r) for r in recs)
                 + " |\n|---|" + "---|" * len(recs))
        for c in conds:
            cells = []
            for rec in recs:
                r = _cell(doc, k, c, rec)
                if r is None:
                    cells.append("–")
                    continue
                cells.append(f"{_f(r['top1'])} / {_f(r['online_accuracy'])} / {_f(_rt(r), 1)} "
                             f"({_f(r['recognition_fraction']['mean'])}) / {_f(r['convergence_fraction']['mean'])} / "
                             f"{_f(r['log_loss_online'])} / {_f(r['brier_online'])}")
            L.append(f"| {c} | " + " | ".join(cells) + " |")
    return "\n".join(L) + "\n"


def render_summary(doc: dict) -> str:
    """The headline tables of ``docs/results.md``: every recogniser at full observability,
    its worst cell, and its averages under noise (the issue's targets)."""
    cols = _columns(doc)
    recs = list(doc["recognizers"])
    res = doc["results"]
    L = ["| recogniser | world | top-1 | acc (1-vs-rest) | macro F1 | online acc | recognition time s (fraction, rate) "
         "| convergence fraction | online log loss | online Brier |", "|---|---|---|---|---|---|---|---|---|---|"]
    for rec in recs:
        for k, _ in cols:
            clean = next((res[k][c][rec] for c in ("sampling-100", "failure-100") if c in res[k]), None)
            if clean is None:
                continue
            rt = clean["recognition_time_s"]
            L.append(f"| {_LABEL.get(rec, rec)} | {doc['worlds'][k]['label']} | {_f(clean['top1'])} | "
                     f"{_f(clean['acc_ovr'])} | {_f(clean['f1'])} | {_f(clean['online_accuracy'])} | "
                     f"{_f(rt['mean'], 1)} ({_f(clean['recognition_fraction']['mean'])}, {_f(rt['rate'])}) | "
                     f"{_f(clean['convergence_fraction']['mean'])} | {_f(clean['log_loss_online'])} | "
                     f"{_f(clean['brier_online'])} |")
    L += ["", "| recogniser | world | worst top-1 (condition) | cells < 0.80 | mean top-1, noise | "
          "mean rec. time s, noise | mean online log loss, noise | mean online Brier, noise |",
          "|---|---|---|---|---|---|---|---|"]
    for rec in recs:
        for k, _ in cols:
            cells = {c: v[rec] for c, v in res[k].items() if rec in v}
            if not cells:
                continue
            worst = min(cells, key=lambda c: cells[c]["top1"])
            low = sum(1 for v in cells.values() if v["top1"] < 0.8)
            noisy = [v for c, v in cells.items() if any(n in c for n in NOISES)]

            def mean(key, sub=None):
                vals = [(v[key][sub] if sub else v[key]) for v in noisy]
                vals = [x for x in vals if x is not None]
                return float(np.mean(vals)) if vals else None

            L.append(f"| {_LABEL.get(rec, rec)} | {doc['worlds'][k]['label']} | {_f(cells[worst]['top1'])} ({worst}) | "
                     f"{low} of {len(cells)} | {_f(mean('top1'))} | {_f(mean('recognition_time_s', 'mean'), 1)} | "
                     f"{_f(mean('log_loss_online'))} | {_f(mean('brier_online'))} |")
    return "\n".join(L) + "\n"


def headline(doc: dict) -> str:
    """A few lines: top-1 at full observability, the worst cell, recognition time, calibration."""
    out = []
    for k, _ in _columns(doc):
        nav = doc["worlds"][k]["navigation"]["events"]
        out.append(f"{k} ({doc['worlds'][k]['label']}): navigation {nav}")
        for rec in doc["recognizers"]:
            res = doc["results"][k]
            clean = next((res[c][rec] for c in res if c in ("sampling-100", "failure-100")), None)
            worst = min(((res[c][rec]["top1"], c) for c in res), default=(None, None))
            s = f"  {rec:10s}"
            if clean:
                s += (f" top-1 {_f(clean['top1'], 3)} acc {_f(clean['acc_ovr'], 3)} online {_f(clean['online_accuracy'], 3)}"
                      f" rec.time {_f(_rt(clean), 2)} s ({_f(clean['recognition_fraction']['mean'])})"
                      f" logloss {_f(clean['log_loss_online'], 3)} brier {_f(clean['brier_online'], 3)};")
            s += f" worst top-1 {_f(worst[0], 3)} ({worst[1]})"
            out.append(s)
    return "\n".join(out)


def render_plots(doc: dict, out: Path) -> list[Path]:
    """accuracy vs observability, accuracy vs SNR, posterior curves, recognition-time
    distributions, accuracy vs fraction seen. Returns the files written."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cols = _columns(doc)
    recs = list(doc["recognizers"])
    res = doc["results"]
    files = []

    def save(fig, name):
        p = out / name
        fig.tight_layout()
        fig.savefig(p, dpi=110)
        plt.close(fig)
        files.append(p)

    # accuracy vs observability per filter type
    fig, axes = plt.subplots(len(cols), 2, figsize=(10, 3.6 * len(cols)), squeeze=False)
    for r_i, (k, j) in enumerate(cols):
        for c_i, mode in enumerate(("sampling", "failure")):
            ax = axes[r_i][c_i]
            for rec in recs:
                xs, ys = [], []
                for p in OBSERVABILITIES:
                    cell = res[k].get(f"{mode}-{_pct(p)}", {}).get(rec)
                    if cell:
                        xs.append(p * 100), ys.append(cell["top1"])
                if xs:
                    ax.plot(xs, ys, "o-", label=_LABEL.get(rec, rec))
            pxs = [p * 100 for p in OBSERVABILITIES if f"{mode}-{_pct(p)}" in PAPER_T12]
            ax.plot(pxs, [PAPER_T12[f"{mode}-{_pct(p / 100)}"][1][j] for p in pxs], "k--", label="paper (top-1 = its prec)")
            ax.set_xscale("log")
            ax.set_xticks([5, 10, 30, 50, 100], ["5", "10", "30", "50", "100"])
            ax.set_ylim(0, 1.02)
            ax.set_xlabel("observability (%)")
            ax.set_ylabel("top-1 accuracy")
            ax.set_title(f"{mode} – {k}")
            ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=7)
    save(fig, "accuracy_vs_observability.png")

    # accuracy vs SNR per noise type
    if any("db" in c for w in res.values() for c in w):
        fig, axes = plt.subplots(len(cols), 3, figsize=(13, 3.6 * len(cols)), squeeze=False)
        for r_i, (k, j) in enumerate(cols):
            for c_i, noise in enumerate(NOISES):
                ax = axes[r_i][c_i]
                for rec_i, rec in enumerate(recs):
                    for p, ls in ((1.0, "-"), (0.5, ":")):
                        xs, ys = [], []
                        for s in SNRS_DB:
                            cell = res[k].get(f"{noise}-{int(s)}db-{_pct(p)}", {}).get(rec)
                            if cell:
                                xs.append(s), ys.append(cell["top1"])
                        if xs:
                            ax.plot(xs, ys, "o" + ls, color=f"C{rec_i}",
                                    label=f"{_LABEL.get(rec, rec)} {_pct(p)}%")
                for p, ls in ((1.0, "-"), (0.5, ":")):
                    ax.plot(SNRS_DB, [PAPER_T12[f"{noise}-{int(s)}db-{_pct(p)}"][1][j] for s in SNRS_DB],
                            "k" + ls, alpha=0.6, label=f"paper {_pct(p)}%")
                ax.set_ylim(0, 1.02)
                ax.set_xlabel("SNR (dB)")
                ax.set_ylabel("top-1 accuracy")
                ax.set_title(f"{noise} – {k}")
                ax.grid(alpha=0.3)
        axes[0][0].legend(fontsize=6)
        save(fig, "accuracy_vs_snr.png")

    # posterior curves of a few trials
    for k, _ in cols:
        cv = doc["curves"].get(k)
        if not cv:
            continue
        trials = sorted(cv, key=int)
        fig, axes = plt.subplots(len(trials), len(recs), figsize=(3.3 * len(recs), 2.4 * len(trials)), squeeze=False)
        names = [g[0] for g in doc["worlds"][k]["goals"]]
        for a, i in enumerate(trials):
            for b, rec in enumerate(recs):
                ax = axes[a][b]
                d = cv[i][rec]
                P = np.asarray(d["p"])
                for g in range(P.shape[1] if P.size else 0):
                    ax.plot(d["t"], P[:, g], label=names[g])
                ax.set_ylim(-0.02, 1.02)
                if a == 0:
                    ax.set_title(_LABEL.get(rec, rec), fontsize=8)
                if b == 0:
                    ax.set_ylabel(f"trial {i}")
                if a == len(trials) - 1:
                    ax.set_xlabel("t (s)")
        axes[0][0].legend(fontsize=6)
        save(fig, f"posteriors_{k}.png")

    # recognition-time distributions (full observability) and accuracy vs fraction seen
    fig, axes = plt.subplots(1, len(cols), figsize=(5 * len(cols), 3.6), squeeze=False)
    fig2, axes2 = plt.subplots(1, len(cols), figsize=(5 * len(cols), 3.6), squeeze=False)
    for c_i, (k, _) in enumerate(cols):
        clean = next((c for c in ("sampling-100", "failure-100") if c in res[k]), None)
        if clean is None:
            continue
        data = [[v for v in res[k][clean][rec]["recognition_times"] if v is not None] for rec in recs]
        ax = axes[0][c_i]
        ax.boxplot([d if d else [np.nan] for d in data], showmeans=True)
        ax.set_xticks(range(1, len(recs) + 1), [r for r in recs], fontsize=8)
        ax.set_ylabel("recognition time (s)")
        ax.set_title(f"full observability – {k}")
        ax.grid(alpha=0.3)
        ax2 = axes2[0][c_i]
        for rec in recs:
            cell = res[k][clean][rec]
            ax2.plot(cell["fractions"], cell["accuracy_vs_fraction"], "o-", label=_LABEL.get(rec, rec))
        ax2.set_ylim(0, 1.02)
        ax2.set_xlabel("fraction of the trajectory seen")
        ax2.set_ylabel("accuracy")
        ax2.set_title(f"full observability – {k}")
        ax2.grid(alpha=0.3)
    axes2[0][0].legend(fontsize=7)
    save(fig, "recognition_time.png")
    save(fig2, "accuracy_vs_fraction.png")
    return files


# ---- command line -----------------------------------------------------------------------------


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="evaluate", description="Offline evaluation of the goal recognisers.")
    sub = p.add_subparsers(dest="cmd", required=True)
    s = sub.add_parser("sweep", help="the paper's Tables 1-4 on our world, beside the baselines")
    s.add_argument("--trials", type=int, default=100, help="seeded trials per world (default 100)")
    s.add_argument("--world", action="append", help="world name or YAML file (repeatable; default: "
                   "test_map and test_map_dynamic)")
    s.add_argument("--goals", help="candidate goals 'x,y;x,y;...' or 'name:x,y;...' (default: the world's)")
    s.add_argument("--conditions", default="all", help="all | observability | noise | comma list of names")
    s.add_argument("--recognizers", default=",".join(RECOGNIZERS), help=f"comma list of {', '.join(RECOGNIZERS)}")
    s.add_argument("--model", help="the recogniser's checkpoint (default: the shipped model)")
    s.add_argument("--agent-model", help="checkpoint of the observed agent that drives the trials (default: "
                   "--model, the paper's setting: the observer knows the agent's policy)")
    s.add_argument("--temperature", action="append", metavar="NAME=T",
                   help="fix a recogniser's temperature instead of tuning it (repeatable)")
    s.add_argument("--critic-head", help="critic head of the GR_DRL measures (default: the recogniser's)")
    s.add_argument("--scan-denoise", help="laser denoising of the GR_DRL measures: auto, median or none "
                   "(default: the recogniser's, auto)")
    s.add_argument("--score-floor", type=float, default=0.0, metavar="F",
                   help="soft floor -F on each observation's likelihood and advantage score (default 0: off)")
    s.add_argument("--tune-on", choices=("model", "agent"), default="model",
                   help="who drives the tuning trials: the recogniser's model (default) or the --agent-model")
    s.add_argument("--tune-trials", type=int, default=30, help="tuning trials per world for the temperatures (0: none)")
    s.add_argument("--seed", type=int, default=0, help="trial i uses seed SEED + i")
    s.add_argument("--max-steps", type=int, default=500, help="step cap per trial")
    s.add_argument("--out", default="docs/results", help="output directory")
    s.add_argument("--cache", default="out/eval_cache", help="trajectory cache directory")
    s.add_argument("--workers", type=int, default=0, help="processes (default: every core)")
    s.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    s.add_argument("--quiet", action="store_true", help="no progress bars")
    rp = sub.add_parser("report", help="re-render tables, summary and plots from a sweep JSON")
    rp.add_argument("json", help="a sweep.json written by 'evaluate sweep'")
    rp.add_argument("--out", help="output directory (default: the JSON's directory)")
    rp.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    sub.add_parser("bag", help="offline recognition over a recorded bag (see 'evaluate bag -h')", add_help=False)
    sub.add_parser("calibrate", help="fit the temperature to recorded bags of the observed robot "
                   "(see 'evaluate calibrate -h')", add_help=False)
    return p


def write_reports(doc: dict, out: Path, plots: bool, wrote: Sequence[Path] = ()) -> None:
    """Tables, summary and (``plots``) the PNGs of a sweep document into ``out``; prints the
    headline and what was written (``wrote``: files the caller wrote before)."""
    (out / "tables.md").write_text(render_tables(doc))
    (out / "summary.md").write_text(render_summary(doc))
    if plots:
        render_plots(doc, out)
    print(headline(doc))
    files = ", ".join(str(p) for p in [*wrote, out / "tables.md", out / "summary.md"])
    print(f"wrote {files}" + (f" and plots in {out}" if plots else ""))


def run_report(args: argparse.Namespace) -> int:
    """``evaluate report sweep.json``: tables.md, summary.md (and plots) again from the JSON."""
    src = Path(args.json)
    try:
        doc = json.loads(src.read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise ValueError(f"{src}: not a readable sweep JSON ({e})") from None
    if not isinstance(doc, dict) or "results" not in doc or "worlds" not in doc:
        raise ValueError(f"{src}: not a sweep JSON (no 'results'/'worlds')")
    out = Path(args.out) if args.out else src.parent
    out.mkdir(parents=True, exist_ok=True)
    write_reports(doc, out, not args.no_plots)
    return 0


def main(argv: Optional[list[str]] = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] == "bag":
        from gr_drl_ros.evaluation import bag as bag_eval

        return bag_eval.main(argv[1:])
    if argv and argv[0] == "calibrate":
        from gr_drl_ros.evaluation import calibrate

        return calibrate.main(argv[1:])
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    from gr_drl_ros.core.td3 import ModelLoadError
    from sim_bridge.world_config import WorldConfigError

    try:
        if args.cmd == "report":
            return run_report(args)
        if args.trials < 1:
            raise ValueError(f"--trials must be >= 1, got {args.trials}")
        return run_sweep(args, argv)
    except (ValueError, FileNotFoundError, ModelLoadError, WorldConfigError) as e:
        print(f"evaluate {args.cmd}: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
