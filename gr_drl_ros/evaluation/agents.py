"""The agent zoo: observed robots that drive a :class:`sim_bridge.world.World` to a goal.

The recogniser is trained as one policy; the robots a user watches are not that policy. Each
agent here models one way a robot (or a person) gets to a goal, so the evaluation can ask how
the recogniser does on robots it was not trained as (design section 5).

The controllers themselves (``self``, ``td3:PATH``, ``planner``, ``dwa``, ``teleop``) are in
:mod:`gr_drl_ros.evaluation.controllers`. This module names them: :func:`parse_agent_spec` reads
``NAME[:key=value,...]``; :func:`make_agent` builds one; :func:`run_trial` drives one trial
and returns the arrays :mod:`gr_drl_ros.evaluation.trajectories` stores; :class:`ZooAgent` is a
spec as an agent of the sweep's rollouts. ``python -m gr_drl_ros.evaluation.agents --report``
prints every agent's own success rate on every evaluation map. No rclpy.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
from dataclasses import dataclass, fields
from typing import Any, NamedTuple, Optional, Sequence

import numpy as np

# the controllers are imported from here by the tests and the sweep's callers
from gr_drl_ros.evaluation.controllers import (Controller, DWAAgent, DWAParams, PlannerAgent,  # noqa: F401
                                               PlannerParams, PolicyParams, TD3Agent, TeleopAgent, TeleopParams)
from gr_drl_ros.evaluation.drivers import EVENTS, file_digest, rollout
from sim_bridge.world_config import Goal, evaluation_maps


# ---- specs --------------------------------------------------------------------------------------

AGENTS: dict[str, tuple[type, Any]] = {
    "self": (TD3Agent, PolicyParams),
    "td3": (TD3Agent, PolicyParams),
    "planner": (PlannerAgent, PlannerParams),
    "dwa": (DWAAgent, DWAParams),
    "teleop": (TeleopAgent, TeleopParams),
}


@dataclass(frozen=True)
class AgentSpec:
    """A parsed ``NAME[:key=value,...]``: the agent's kind and its parameters."""

    kind: str
    params: Any  #: the kind's frozen parameter dataclass

    @property
    def label(self) -> str:
        """The spec written back, only the fields that differ from the defaults."""
        default = AGENTS[self.kind][1]()
        diff = [f"{f.name}={getattr(self.params, f.name)}" for f in fields(self.params)
                if getattr(self.params, f.name) != getattr(default, f.name)]
        if self.kind == "td3":
            return f"td3:{self.params.path}"
        if self.kind == "self":  # its path is the recogniser's model, said elsewhere
            return "self"
        return self.kind + (":" + ",".join(diff) if diff else "")


def _convert(kind: str, f: dataclasses.Field, text: str) -> Any:
    default = f.default
    try:
        if isinstance(default, bool):
            if text.lower() not in ("true", "false", "1", "0"):
                raise ValueError
            return text.lower() in ("true", "1")
        if isinstance(default, int):
            return int(text)
        if isinstance(default, float):
            return float(text)
        if isinstance(default, tuple):
            lo, hi = (float(x) for x in text.split("/"))
            return (lo, hi)
    except ValueError:
        raise ValueError(f"agent '{kind}': {f.name}={text!r} is not a valid "
                         f"{type(default).__name__}" + (" (write lo/hi)" if isinstance(default, tuple) else "")
                         ) from None
    return text


def parse_agent_spec(spec: str, self_model: str = "") -> AgentSpec:
    """Read ``NAME[:key=value,...]``; ``td3:PATH`` takes the model path after the colon
    (``td3:path=PATH,...`` also works); ``self`` drives with ``self_model``.

    Raises:
        ValueError: an unknown agent, an unknown key (the message lists the known ones) or a
            value of the wrong type.
    """
    if not isinstance(spec, str) or not spec.strip():
        raise ValueError(f"agent spec must be a non-empty string, got {spec!r}")
    kind, _, rest = spec.strip().partition(":")
    if kind not in AGENTS:
        raise ValueError(f"unknown agent {kind!r} in spec {spec!r} (known: {sorted(AGENTS)})")
    cls = AGENTS[kind][1]
    known = {f.name: f for f in fields(cls)}
    kw: dict[str, Any] = {}
    if kind == "td3" and rest and "=" not in rest:
        kw["path"] = rest
    elif rest:
        for item in rest.split(","):
            key, eq, val = item.partition("=")
            key = key.strip()
            if not eq:
                raise ValueError(f"agent spec {spec!r}: expected key=value, got {item!r}")
            if key not in known:
                raise ValueError(f"agent '{kind}' has no parameter {key!r} (known: {sorted(known)})")
            kw[key] = _convert(kind, known[key], val.strip())
    if kind == "self":
        if "path" in kw:
            raise ValueError("agent 'self' drives with the recogniser's model; use td3:PATH for another")
        kw["path"] = self_model
    if kind == "td3" and not kw.get("path"):
        raise ValueError(f"agent spec {spec!r}: td3 needs a model path (td3:PATH)")
    return AgentSpec(kind, cls(**kw))


def make_agent(spec: str | AgentSpec, self_model: str = "") -> Controller:
    """Build an agent from a spec string (see :func:`parse_agent_spec`) or a parsed spec."""
    s = parse_agent_spec(spec, self_model) if isinstance(spec, str) else spec
    cls = AGENTS[s.kind][0]
    if cls is TD3Agent:
        return TD3Agent(s.params, s.kind)
    return cls(s.params)


# ---- trials -------------------------------------------------------------------------------------


def run_trial(agent: Controller, world, goal: Optional[Goal], seed: int, max_steps: int = 500) -> dict:
    """Drive one trial with a controller (:func:`gr_drl_ros.evaluation.drivers.rollout`, the
    loop every trial of the evaluation runs): the goal is reached below the world's
    ``goal_tolerance``; with ``goal`` None the world draws one (a training world's random goal).

    Returns:
        ``pose``, ``ranges`` (float32), ``prev_cmd``, ``cmd``, ``moving`` (one row per control
        step, the step at which the goal is reached excluded) and ``event`` (an index into
        :data:`EVENTS`).
    """
    return rollout(world, _Given(agent), goal, seed, max_steps)


@dataclass(frozen=True)
class _Step:
    v: float
    omega: float
    reached: bool


class _ControllerDriver:
    """A zoo controller as a :class:`gr_drl_ros.evaluation.drivers.Driver`: the goal is
    reached below the world's tolerance; commands are clamped as the simulator clamps them."""

    def __init__(self, controller: Controller, world, goal: Goal):
        self.controller, self.world, self.goal = controller, world, goal
        self.prev_cmd = (0.0, 0.0)

    def step(self, pose: Sequence[float], ranges: np.ndarray) -> _Step:
        if math.hypot(self.goal.x - pose[0], self.goal.y - pose[1]) < self.world.cfg.goal_tolerance:
            return _Step(0.0, 0.0, True)
        v, omega = self.world.clamp_command(*self.controller.act(pose, ranges, self.prev_cmd))
        self.prev_cmd = (v, omega)
        return _Step(v, omega, False)


class _Given:
    """One controller instance as an agent of the rollout (used by :func:`run_trial`)."""

    def __init__(self, controller: Controller):
        self.controller = controller

    def drive(self, world, goal: Goal, seed: int) -> _ControllerDriver:
        self.controller.reset(world, goal, seed=seed)
        return _ControllerDriver(self.controller, world, goal)


_CONTROLLERS: dict = {}


@dataclass(frozen=True)
class ZooAgent:
    """An agent of the zoo by its spec (``planner:speed=0.4``), as the sweep's rollout workers
    get it (:class:`gr_drl_ros.evaluation.drivers.Agent`: small, picklable, part of the cache
    key through :meth:`identity`).

    Attributes:
        spec: ``NAME[:key=value,...]`` (see :func:`parse_agent_spec`).
        self_model: the recogniser's checkpoint, which ``self`` drives with.
    """

    spec: str
    self_model: str = ""

    def parsed(self) -> "AgentSpec":
        return parse_agent_spec(self.spec, self.self_model)

    def drive(self, world, goal: Goal, seed: int) -> _ControllerDriver:
        key = (self.spec, self.self_model)
        if key not in _CONTROLLERS:
            _CONTROLLERS[key] = make_agent(self.spec, self.self_model)
        return _Given(_CONTROLLERS[key]).drive(world, goal, seed)

    def identity(self) -> dict:
        s = self.parsed()
        out = {"agent": [s.kind, repr(s.params)]}
        if s.kind in ("self", "td3"):
            from gr_drl_ros.paths import resolve

            out["agent_model"] = file_digest(resolve(s.params.path))
        return out

    def describe(self) -> dict:
        return {"agent": self.parsed().label}


# ---- the success report ---------------------------------------------------------------------------

REPORT_AGENTS = ("self", "planner", "dwa", "teleop")


#: a report worker's worlds (by name) and agents (by spec), built once per process
_WORKER_WORLDS: dict = {}
_WORKER_AGENTS: dict = {}


class _ReportJob(NamedTuple):
    """Trial ``trial`` of one agent on one world (its goal and seed as in :func:`success_report`)."""

    spec: str
    self_model: str
    world: str
    trial: int
    trials: int
    seed: int
    max_steps: int


def _report_job(job: _ReportJob) -> tuple[str, str, str, float]:
    """(spec, world, outcome event, duration in sim seconds) of one trial."""
    from sim_bridge.world import World
    from sim_bridge.world_config import load_world

    from gr_drl_ros.evaluation.trajectories import balanced_goals

    if job.world not in _WORKER_WORLDS:
        _WORKER_WORLDS[job.world] = World(load_world(job.world), seed=0)
    if job.spec not in _WORKER_AGENTS:
        _WORKER_AGENTS[job.spec] = make_agent(job.spec, job.self_model)
    world, agent = _WORKER_WORLDS[job.world], _WORKER_AGENTS[job.spec]
    goals = world.cfg.goals
    goal = goals[int(balanced_goals(job.trials, len(goals), job.seed)[job.trial])] if goals else None
    result = run_trial(agent, world, goal, job.seed + job.trial, job.max_steps)
    return job.spec, job.world, EVENTS[result["event"]], len(result["pose"]) * world.cfg.dt


def success_report(specs: Sequence[str], worlds: Sequence[str], trials: int, seed: int = 10_000,
                   max_steps: int = 500, workers: int = 1, self_model: str = "",
                   progress=None) -> dict:
    """Each agent's own outcome counts on each world: ``{spec: {world: {event: count, ...,
    "mean_duration_s": ...}}}``. Trial i of a world uses seed ``seed + i`` and the i-th goal
    of the balanced shuffle :func:`gr_drl_ros.evaluation.trajectories.balanced_goals`
    (``trials`` goals, seeded by ``seed``), as :func:`~gr_drl_ros.evaluation.trajectories.generate`
    draws them, the same for every agent."""
    from gr_drl_ros.evaluation.trajectories import each_result

    for s in specs:  # fail on a bad spec before starting anything
        parse_agent_spec(s, self_model or "x")
    jobs = [_ReportJob(s, self_model, w, i, trials, seed, max_steps) for s in specs for w in worlds for i in range(trials)]
    out: dict = {s: {w: {"goal": 0, "collision": 0, "timeout": 0, "durations": []} for w in worlds} for s in specs}
    for spec, w, event, dur in each_result(_report_job, jobs, workers, chunksize=2):
        cell = out[spec][w]
        cell[event] += 1
        cell["durations"].append(dur)
        if progress:
            progress(1)
    for s in specs:
        for w in worlds:
            c = out[s][w]
            c["mean_duration_s"] = float(np.mean(c.pop("durations")))
            c["success"] = c["goal"] / trials
    return out


def main(argv: Optional[Sequence[str]] = None) -> int:
    """``python -m gr_drl_ros.evaluation.agents --report``: every agent's success rate."""
    from gr_drl_ros.paths import DEFAULT_MODEL

    ap = argparse.ArgumentParser(prog="python -m gr_drl_ros.evaluation.agents", description=__doc__.split("\n")[0])
    ap.add_argument("--report", action="store_true", help="print each agent's success rate per world")
    ap.add_argument("--agent", action="append", help=f"agent spec NAME[:key=value,...] (repeatable; default {list(REPORT_AGENTS)})")
    ap.add_argument("--world", action="append", help="world name or file (repeatable; default: every "
                    "evaluation map, static and dynamic)")
    ap.add_argument("--trials", type=int, default=20)
    ap.add_argument("--seed", type=int, default=10_000)
    ap.add_argument("--max-steps", type=int, default=500)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--model", default=DEFAULT_MODEL, help="the model 'self' drives with")
    a = ap.parse_args(argv)
    if not a.report:
        ap.print_help()
        return 0
    if a.trials < 1:
        ap.error(f"--trials must be >= 1, got {a.trials}")
    specs = a.agent or list(REPORT_AGENTS)
    worlds = a.world or [w for m in evaluation_maps() for w in (m, f"{m}_dynamic")]
    try:
        for s in specs:
            parse_agent_spec(s, a.model)
    except ValueError as e:
        ap.error(str(e))
    from tqdm import tqdm

    with tqdm(total=len(specs) * len(worlds) * a.trials, desc="trials", file=sys.stderr) as bar:
        rep = success_report(specs, worlds, a.trials, a.seed, a.max_steps, a.workers, a.model, bar.update)
    width = max(len(w) for w in worlds)
    print(f"success rate of each agent ({a.trials} trials per world, seeds {a.seed}..{a.seed + a.trials - 1}, "
          f"max {a.max_steps} steps); collisions / timeouts in brackets")
    print(f"{'world':<{width}} | " + " | ".join(f"{s:>18}" for s in specs))
    for w in worlds:
        cells = [f"{rep[s][w]['success']:.2f} ({rep[s][w]['collision']}/{rep[s][w]['timeout']}) {rep[s][w]['mean_duration_s']:4.1f}s"
                 for s in specs]
        print(f"{w:<{width}} | " + " | ".join(f"{c:>18}" for c in cells))
    return 0


if __name__ == "__main__":
    sys.exit(main())
