"""``evaluate sweep``: the orchestration of the paper's experiments on our worlds.

1. **Trajectories** (:mod:`gr_drl_ros.evaluation.trajectories`): per world, ``trials`` seeded
   trials driven by the observed agent, and ``tune_trials`` tuning trials on other seeds,
   produced once and cached.
2. **Temperatures** (:mod:`gr_drl_ros.evaluation.tuning`): each recogniser's temperature is
   fitted on the tuning trials (clean, sparse and noisy conditions, every world) by the lowest
   online log loss over its grid, then frozen for the sweep; ``--temperature NAME=T`` fixes one.
3. **Conditions x worlds** (:mod:`gr_drl_ros.evaluation.jobs`): every recogniser on the same
   filtered observations of every trial, summarised by :mod:`gr_drl_ros.core.metrics`.
4. **The document**: ``<out>/sweep.json`` with the command, the model, the worlds, the tuned
   temperatures and the results; then the reports of :mod:`gr_drl_ros.evaluation.report`.

Work is spread over every core (one process per core, one torch thread each) with progress
bars. No rclpy.
"""

from __future__ import annotations

import contextlib
import json
import math
import multiprocessing as mp
import os
import sys
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Callable, Iterable, Optional, Sequence

import numpy as np

from gr_drl_ros.evaluation.conditions import Condition, parse_goals, standard_conditions
from gr_drl_ros.evaluation.jobs import (COST_PLANNERS, FITTED_TEMPERATURES, GRDRL_MEASURES, RECOGNIZERS, REFERENCES,
                                        ConditionJob, TuningJob, WorldSetup, clear_worker_cache, grdrl_config,
                                        run_condition_job, run_tuning_job)
from gr_drl_ros.evaluation.tuning import (TUNE_CONDITIONS, TUNE_FILTER_OFFSET, TUNE_SEED0, GridLoss, fit_temperature,
                                          temperature_grid)

DEFAULT_WORLDS = ("test_map", "test_map_dynamic")


def evaluation_worlds() -> tuple:
    """Every shipped evaluation map, static then dynamic: the test map and each ``eval_*``
    (none of them is used in training, tuning or checkpoint selection)."""
    from sim_bridge.world_config import evaluation_maps

    static = evaluation_maps()
    return tuple(static + [f"{name}_dynamic" for name in static])


def expand_worlds(names: Sequence[str]) -> tuple:
    """World names with ``evaluation`` replaced by :func:`evaluation_worlds`."""
    out: list = []
    for name in names:
        out += list(evaluation_worlds()) if name == "evaluation" else [name]
    return tuple(out)


@dataclass(frozen=True)
class SweepOptions:
    """What ``evaluate sweep`` was asked to do (its flags, parsed)."""

    command: str  #: the command line, recorded in the JSON
    conditions: tuple  #: :class:`~gr_drl_ros.evaluation.conditions.Condition` s, in order
    recognizers: tuple = RECOGNIZERS
    trials: int = 100
    worlds: tuple = DEFAULT_WORLDS  #: world names or YAML files
    goals: Optional[str] = None  #: candidate goals replacing the worlds' ('x,y;...')
    model: Optional[str] = None  #: the recogniser's checkpoint (None: the shipped model)
    agent_model: Optional[str] = None  #: the observed agent's checkpoint (None: ``model``)
    #: the observed agent as a spec of the agent zoo (``planner:speed=0.4``; see
    #: :mod:`gr_drl_ros.evaluation.agents`), instead of ``agent_model``
    agent: Optional[str] = None
    fixed_temperatures: tuple = ()  #: ((recogniser, T), ...) instead of tuning
    critic_head: Optional[str] = None
    scan_denoise: Optional[str] = None
    score_floor: float = 0.0
    tune_on: str = "model"  #: who drives the tuning trials: "model" or "agent"
    tune_trials: int = 30
    seed: int = 0
    max_steps: int = 500
    out: str = "docs/results"
    cache: str = "out/eval_cache"
    workers: int = 0  #: processes (0: every core)
    ray: str = ""  #: Ray cluster address (auto, HOST:PORT, local), "" for the local process pool
    plots: bool = True
    quiet: bool = False

    def __post_init__(self) -> None:
        if self.trials < 1:
            raise ValueError(f"--trials must be >= 1, got {self.trials}")
        if self.tune_trials < 0:
            raise ValueError(f"--tune-trials must be >= 0, got {self.tune_trials}")
        if not self.conditions:
            raise ValueError("no conditions")
        if self.agent and self.agent_model:
            raise ValueError("--agent and --agent-model both name the observed agent; give one")

    def recognizer_settings(self) -> dict:
        """The GR_DRL settings given on the command line (the recogniser's defaults otherwise)."""
        return {k: v for k, v in (("critic_head", self.critic_head), ("scan_denoise", self.scan_denoise)) if v}


def parse_recognizers(spec: str) -> tuple:
    """A comma list of recogniser names.

    Raises:
        ValueError: an unknown name or an empty list.
    """
    names = tuple(r.strip() for r in spec.split(",") if r.strip())
    bad = [r for r in names if r not in RECOGNIZERS]
    if bad or not names:
        raise ValueError(f"unknown recogniser '{bad[0] if bad else ''}' (known: {', '.join(RECOGNIZERS)})")
    return names


def parse_temperatures(tokens: Iterable[str]) -> tuple:
    """``NAME=T`` tokens -> ((name, T), ...).

    Raises:
        ValueError: an unknown recogniser, or a temperature that is not a finite number > 0.
    """
    fixed = {}
    for token in tokens:
        name, _, value = token.partition("=")
        if name not in RECOGNIZERS:
            raise ValueError(f"--temperature {token}: unknown recogniser '{name}'")
        try:
            fixed[name] = float(value)
        except ValueError:
            raise ValueError(f"--temperature {token}: '{value}' is not a number") from None
        if not (math.isfinite(fixed[name]) and fixed[name] > 0):
            raise ValueError(f"--temperature {token}: must be a finite number > 0")
    return tuple(fixed.items())


def display_path(path: str | os.PathLike) -> str:
    """A path as reports name it: relative to the source checkout when inside it, else as given,
    so that no generated file names a folder of the machine that wrote it."""
    from gr_drl_ros.paths import SOURCE_ROOT

    try:
        return Path(path).resolve().relative_to(SOURCE_ROOT.resolve()).as_posix()
    except ValueError:
        return str(path)


@dataclass(frozen=True)
class SweepWorld:
    """One world of the sweep: its configuration, candidate goals and label."""

    config: object  #: :class:`sim_bridge.world_config.WorldConfig`
    goals: tuple  #: :class:`sim_bridge.world_config.Goal` s

    @property
    def label(self) -> str:
        return "dynamic" if self.config.moving.count > 0 else "static"


def load_worlds(options: SweepOptions) -> dict:
    """World name -> :class:`SweepWorld`.

    Raises:
        ValueError: a world without goals (and no ``--goals``), or a world given twice.
    """
    from sim_bridge.world_config import load_world

    worlds = {}
    for name in options.worlds:
        cfg = load_world(name)
        goals = parse_goals(options.goals) if options.goals else cfg.goals
        if not goals:
            raise ValueError(f"world '{cfg.name}' lists no goals; pass --goals")
        if cfg.name in worlds:
            raise ValueError(f"world '{cfg.name}' given twice")
        worlds[cfg.name] = SweepWorld(cfg, tuple(goals))
    return worlds


def _resolve_models(options: SweepOptions):
    """(recogniser's model, observed agent: its checkpoint or a zoo agent), loaded once to fail
    early and clearly."""
    from gr_drl_ros import paths
    from gr_drl_ros.core.td3 import load_policy

    model = str(paths.resolve(options.model)) if options.model else paths.default_model()
    load_policy(model)
    if options.agent:
        from gr_drl_ros.evaluation.agents import ZooAgent

        agent = ZooAgent(options.agent, model)
        agent.identity()  # a bad spec or model is refused here, not in a worker
        return model, agent
    agent = str(paths.resolve(options.agent_model)) if options.agent_model else model
    if agent != model:
        load_policy(agent)
    return model, agent


def world_setup(key: str, world: SweepWorld, trajectories: str, model: str, options: SweepOptions,
                temperatures: dict) -> WorldSetup:
    """The worker setup of one world with the given temperatures (each configuration's default where absent)."""
    from gr_drl_ros.core.baselines import CostConfig
    from gr_drl_ros.core.recognizer import FLOORED_MEASURES
    from gr_drl_ros.core.reference import ReferenceConfig

    def grdrl(m):
        kw = {"temperature": temperatures[m]} if m in temperatures else {}
        cfg = grdrl_config(m, **kw, **options.recognizer_settings())
        return replace(cfg, score_floor=options.score_floor if cfg.measure in FLOORED_MEASURES else 0.0)

    grdrl = tuple((m, grdrl(m)) for m in GRDRL_MEASURES if m in options.recognizers)
    costs = tuple((c, CostConfig(temperature=temperatures.get(c, FITTED_TEMPERATURES[c]), planner=planner))
                  for c, planner in COST_PLANNERS.items() if c in options.recognizers)
    references = tuple((r, ReferenceConfig(temperature=temperatures.get(r, FITTED_TEMPERATURES[r])))
                       for r in REFERENCES if r in options.recognizers)
    return WorldSetup(key, trajectories, world.config.source, model,
                      tuple((g.x, g.y) for g in world.goals), grdrl, costs, references)


def _imap(pool, fn: Callable, jobs: Sequence):
    return pool.imap_unordered(fn, jobs) if pool is not None else map(fn, jobs)


def _bar(options: SweepOptions, total: int, desc: str, unit: str):
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit=unit, file=sys.stderr, disable=options.quiet)


# ---- the stages ------------------------------------------------------------------------------


@dataclass(frozen=True)
class WorldTrajectories:
    """The cached trajectory sets of one world."""

    sweep: str  #: the sweep's trials (cache file)
    tuning: Optional[str]  #: the tuning trials (None: no tuning trials)
    navigation: dict  #: how the sweep's trials ended, for the JSON


def make_trajectories(pool, worlds: dict, model: str, agent, options: SweepOptions, workers: int) -> dict:
    """World name -> :class:`WorldTrajectories`, generated where the cache has none.

    The observed agent drives the sweep's trials; the temperatures are tuned on drives of the
    recogniser's own model (an observer with no data of another agent) unless ``tune_on`` is
    ``agent`` (an observer with a few recorded runs of the agent it watches).
    """
    from gr_drl_ros.evaluation.trajectories import load_or_generate

    tuner = agent if options.tune_on == "agent" else model  # an agent of the zoo or a checkpoint
    out = {}
    for key, world in worlds.items():
        files, navigation = {}, {}
        for kind, n, seed0, driver in (("sweep", options.trials, options.seed, agent),
                                       ("tune", options.tune_trials, TUNE_SEED0 + options.seed, tuner)):
            if n <= 0:
                continue
            with _bar(options, n, f"trajectories {key} ({kind})", "trial") as bar:
                trajectories, path, hit = load_or_generate(world.config, world.goals, driver, n, Path(options.cache),
                                                           seed0, options.max_steps, workers, progress=bar.update,
                                                           pool=pool)
                if hit:
                    bar.update(n - bar.n)
            files[kind] = str(path)
            if kind == "sweep":
                durations = [trajectories.duration(i) for i in range(len(trajectories))]
                navigation = {"events": trajectories.event_counts(), "cache": display_path(path), "from_cache": hit,
                              "mean_duration_s": round(float(np.mean(durations)), 2)}
        out[key] = WorldTrajectories(files["sweep"], files.get("tune"), navigation)
    return out


def tune_temperatures(pool, setups: Sequence[WorldSetup], recognizers: Sequence[str], progress=None) -> dict:
    """Fit each recogniser's temperature on the tuning trials: the lowest online log loss
    (:func:`gr_drl_ros.evaluation.tuning.fit_temperature` with no tolerance) over its grid,
    averaged over the tuning trials of every world under
    :data:`~gr_drl_ros.evaluation.tuning.TUNE_CONDITIONS`.

    Returns:
        ``{recogniser: {"temperature": T, "log_loss_online": value, "grid": [[T, loss], ...]}}``.
    """
    standard = {c.name: (i, c) for i, c in enumerate(standard_conditions())}
    # tuning conditions take filter seeds of their own, unlike any of the sweep's
    jobs = [TuningJob(s, standard[name][1], TUNE_FILTER_OFFSET + standard[name][0], tuple(recognizers))
            for s in setups for name in TUNE_CONDITIONS]
    totals = {r: GridLoss.zeros(len(temperature_grid(r))) for r in recognizers}
    # summed in job order, not in the order the workers finish: a float sum depends on its order
    for result in (pool.imap(run_tuning_job, jobs) if pool is not None else map(run_tuning_job, jobs)):
        for r in recognizers:
            totals[r] = totals[r] + result[r]
        if progress:
            progress(1)
    out = {}
    for r in recognizers:
        fit = fit_temperature(temperature_grid(r), totals[r].mean_log_loss())
        out[r] = {"temperature": fit.temperature, "log_loss_online": fit.log_loss,
                  "grid": [[T, loss] for T, loss in zip(fit.grid, fit.losses)]}
    return out


def run_conditions(pool, setups: Sequence[WorldSetup], conditions: Sequence[Condition],
                   recognizers: Sequence[str], options: SweepOptions) -> tuple[dict, dict]:
    """Every condition on every world: (world -> condition -> recogniser -> summary, in the
    order of ``conditions``; world -> posterior curves of the first clean condition)."""
    jobs = []
    for setup in setups:
        curves_taken = False
        for index, condition in enumerate(conditions):
            keep = condition.is_clean and not curves_taken
            curves_taken = curves_taken or keep
            jobs.append(ConditionJob(setup, condition, index, tuple(recognizers), keep))
    results: dict = {s.world_key: {} for s in setups}
    curves: dict = {}
    with _bar(options, len(jobs), "conditions", "cond") as bar:
        for result in _imap(pool, run_condition_job, jobs):
            results[result.world_key][result.condition] = result.summaries
            if result.curves:
                curves[result.world_key] = result.curves
            bar.update(1)
    order = [c.name for c in conditions]
    return {k: {c: v[c] for c in order if c in v} for k, v in results.items()}, curves


def _agent_record(agent, model: str) -> Optional[dict]:
    """What the JSON says of the observed agent (None: the recogniser's own policy, by path)."""
    from gr_drl_ros.evaluation.drivers import file_digest

    if not isinstance(agent, str):
        return {"spec": agent.describe()["agent"], "upper_bound": agent.describe()["agent"] == "self"}
    return None if agent == model else {"path": display_path(agent), "sha256": file_digest(agent)}


def sweep_document(options: SweepOptions, worlds: dict, trajectories: dict, model: str, agent,
                   recognizers: dict, tuned: dict, results: dict, curves: dict, started: float) -> dict:
    """The sweep's JSON document (``recognizers``: name -> its configuration as recorded)."""
    from gr_drl_ros.evaluation.drivers import file_digest

    mtime = time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(os.path.getmtime(model)))
    return {
        "command": options.command,
        "created": time.strftime("%Y-%m-%d %H:%M:%S %Z"),
        "wall_time_s": round(time.time() - started, 1),
        "model": {"path": display_path(model), "mtime": mtime, "sha256": file_digest(model)},
        "agent_model": _agent_record(agent, model),
        "trials": options.trials, "seed": options.seed, "max_steps": options.max_steps,
        "worlds": {k: {"label": w.label, "source": display_path(w.config.source),
                       "goals": [[g.name, g.x, g.y] for g in w.goals], "navigation": trajectories[k].navigation}
                   for k, w in worlds.items()},
        "conditions": [asdict(c) for c in options.conditions],
        "recognizers": recognizers,
        "temperature_tuning": {"trials_per_world": options.tune_trials, "seed0": TUNE_SEED0 + options.seed,
                               "conditions": list(TUNE_CONDITIONS),
                               "driven_by": options.tune_on,
                               "objective": "online log loss (posterior at 10%..100% of each trajectory)",
                               "result": tuned, "fixed": dict(options.fixed_temperatures)},
        "results": results,
        "curves": curves,
    }


@contextlib.contextmanager
def worker_pool(workers: int, ray: str = ""):
    """A process pool of ``workers`` (None for one: the jobs run in this process), or the Ray
    cluster at ``ray`` (:mod:`gr_drl_ros.evaluation.ray_pool`), closed and the workers' cache
    cleared afterwards."""
    from gr_drl_ros.evaluation.trajectories import init_worker

    if ray:
        from gr_drl_ros.evaluation.ray_pool import RayPool

        pool = RayPool(ray, workers)
    else:
        pool = mp.get_context("spawn").Pool(workers, initializer=init_worker) if workers > 1 else None
    try:
        yield pool
    finally:
        if pool is not None:
            pool.close()
            pool.join()
        clear_worker_cache()


def run_sweep(options: SweepOptions) -> dict:
    """Run the sweep, write ``sweep.json`` and the reports into ``options.out``; returns the document."""
    from gr_drl_ros.core.recognizer import RecognizerConfig
    from gr_drl_ros.evaluation.report import write_reports

    started = time.time()
    model, agent = _resolve_models(options)
    RecognizerConfig(**options.recognizer_settings(), score_floor=options.score_floor)  # refuse bad settings early
    worlds = load_worlds(options)
    out = Path(options.out)
    out.mkdir(parents=True, exist_ok=True)
    workers = max(1, options.workers or os.cpu_count() or 1)
    fixed = dict(options.fixed_temperatures)
    with worker_pool(workers, options.ray) as pool:
        trajectories = make_trajectories(pool, worlds, model, agent, options, workers)
        tuned = {}
        need = [r for r in options.recognizers if r not in fixed]
        tuning = {k: t.tuning for k, t in trajectories.items() if t.tuning}
        if need and tuning:
            setups = [world_setup(k, worlds[k], path, model, options, {}) for k, path in tuning.items()]
            with _bar(options, len(setups) * len(TUNE_CONDITIONS), "temperatures", "cond") as bar:
                tuned = tune_temperatures(pool, setups, need, bar.update)
        # fixed, else tuned, else each recogniser's fitted-once value (world_setup)
        temperatures = {r: fixed[r] if r in fixed else tuned[r]["temperature"]
                        for r in options.recognizers if r in fixed or r in tuned}
        setups = [world_setup(k, w, trajectories[k].sweep, model, options, temperatures) for k, w in worlds.items()]
        results, curves = run_conditions(pool, setups, options.conditions, options.recognizers, options)
    recognizers = {r: setups[0].describe(r) for r in options.recognizers}
    doc = sweep_document(options, worlds, trajectories, model, agent, recognizers, tuned, results, curves, started)
    if options.ray:  # where the jobs ran (not a result: the results do not depend on it)
        doc["ray"] = {"address": options.ray, "nodes": len(pool.nodes), "jobs_by_node": dict(pool.jobs_by_node)}
        print(pool.summary())
    (out / "sweep.json").write_text(json.dumps(doc, indent=1))
    write_reports(doc, out, options.plots, wrote=[out / "sweep.json"])
    print(f"wall time {doc['wall_time_s']} s")
    return doc


def run_agents(options: SweepOptions, agents: Sequence[str]) -> list[dict]:
    """One sweep per observed robot of the zoo, each into ``<out>/<agent>/``, then the agents x
    maps matrix (:mod:`gr_drl_ros.evaluation.matrix`) into ``<out>``; returns the documents."""
    from dataclasses import replace

    from gr_drl_ros.evaluation.matrix import agent_slug, write_matrix

    if options.agent_model:
        raise ValueError("--agent and --agent-model both name the observed agent; give one")
    docs = []
    for spec in agents:
        sub = replace(options, agent=spec, out=str(Path(options.out) / agent_slug(spec)))
        docs.append((spec, run_sweep(sub)))
    written = write_matrix(docs, Path(options.out))
    print("wrote " + ", ".join(display_path(p) for p in written))
    return [d for _, d in docs]
