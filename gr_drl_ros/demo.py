"""``demo``: the live demo (the README's main job, ``make demo``).

    demo [--world test_map_dynamic] [--goal G3] [--seed 0] [--rate 2.0] [--out out/demo]
         [--no-record] [--timeout 120] [--model PATH] [--agent-model PATH | --agent planner] [--domain-id N]
         [--noise gaussian --snr-db 10] [--observability 0.3] [--filter-mode failure]
         [--temperature T] [--score-floor F] [--forgetting F]

One command starts, each as its own process in a fresh ROS domain (``ROS_DOMAIN_ID`` picked
free, ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``): ``sim_node`` (the test map, seeded),
``navigator_node`` driving to the true goal (drawn from the world's goals with ``--seed``,
or ``--goal``), ``recognizer_node`` and ``record_bag`` (into ``<out>/bag``). The demo itself
subscribes to ``goal_estimate``, ``odom`` and ``true_goal`` and prints a live line of the
posterior::

    t=12.3s  G1 0.02 | G2 0.05 | G3 0.88* | G4 0.03 | G5 0.02   true=G3

It stops when the robot is within the world's goal tolerance of the true goal (plus a short
grace for the last estimates) or after ``--timeout`` wall seconds, stops every child with
SIGINT (so the bag is closed properly), and writes ``<out>/demo.png`` (map, goals,
trajectory; posterior of each goal over time), ``<out>/posteriors.csv`` and the children's
logs in ``<out>/logs/``. The last line sums it up: the true goal, the final estimate and the
recognition time (first time the argmax was right at three consecutive updates).

``--noise``/``--snr-db``/``--observability``/``--filter-mode`` set the recogniser's observation
filters (its ``noise``, ``snr_db``, ``observability`` and ``filter_mode`` parameters): the
recogniser then sees what a degraded observer would, live; the robot and the bag are not
affected (the bag records the clean topics and the recogniser's estimates).
``--agent-model`` makes the navigator drive with another checkpoint than the recogniser's
(``--model``): the observed robot is then not the recogniser's own policy, as with any real
robot it watches; ``--agent planner`` (or ``dwa``, ``teleop``, with ``:key=value,...``) makes it
drive with an agent of the evaluation's zoo instead, a grid planner, a local planner or a person
with a joystick (the navigator's ``agent`` parameter); ``--temperature``/``--score-floor``/``--forgetting`` set those recogniser parameters (e.g.
from ``evaluate calibrate`` on bags of that robot).

The nodes and their settings come from :class:`gr_drl_ros.nodes.stack.DemoStack`, the same
description ``launch/demo.launch.py`` starts, each node's params file from ``config/`` first.
The simulator is started paused (a tiny real-time factor) and set to ``--rate`` once every
node is subscribed to every topic it needs, so neither the recogniser nor the bag misses the
first steps.

What the demo prints and writes is :mod:`gr_drl_ros.demo_output`, its child processes
:mod:`gr_drl_ros.demo_processes`; this module reads the arguments and runs the steps.

Exit codes: 0 when the run finished (goal reached or timeout), 1 when a child process died
(the tail of its log is shown), 2 on bad arguments.
"""

from __future__ import annotations

import argparse
import math
import os
import shutil
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Optional, Sequence

import numpy as np

# what the demo shows and writes; the tests import these names from here
from gr_drl_ros.demo_output import PosteriorLog, Summary, format_line, plot, summarise  # noqa: F401
from gr_drl_ros.demo_processes import Child, ChildDied, check_children, child_env, start_children, stop_children
# the domain-id lock files are shared with the test suite's allocator, so demo runs and test
# runs on one machine never pick the same domain
from gr_drl_ros.nodes.domain_ids import allocate_domain_id
from gr_drl_ros.nodes.stack import DEFAULT_WORLD, DemoStack, NodeSpec, goals_of

PAUSED_RTF = 0.001  #: the simulator's real-time factor until every node is up
GRACE_S = 1.5  #: wall seconds to keep listening after the goal is reached
STARTUP_TIMEOUT_S = 120.0  #: wall seconds for every node to come up (torch imports are slow here)


# ---- pure helpers (no rclpy) -----------------------------------------------------------------


def pick_goal(goal_names: Sequence[str], goal: Optional[str], seed: int) -> str:
    """The true goal: ``goal`` if given (must be one of ``goal_names``), else a seeded draw."""
    if goal is not None:
        if goal not in goal_names:
            raise ValueError(f"--goal {goal!r} is not a goal of this world (has {list(goal_names)})")
        return goal
    return goal_names[int(np.random.default_rng(seed).integers(len(goal_names)))]


# ---- the run ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class DemoArgs:
    world: str
    goal: Optional[str]
    seed: int
    rate: float
    out: Path
    record: bool
    timeout: float
    model: Optional[str]
    domain_id: Optional[int]
    noise: str = "none"
    snr_db: float = 50.0
    observability: float = 1.0
    filter_mode: str = "sampling"
    agent_model: Optional[str] = None
    agent: Optional[str] = None
    temperature: Optional[float] = None
    score_floor: Optional[float] = None
    forgetting: Optional[float] = None

    def recognizer_parameters(self) -> dict:
        """``recognizer_node`` parameters: the observation filters, and the temperature, score
        floor and forgetting when given."""
        out = {"noise": self.noise, "snr_db": float(self.snr_db), "observability": float(self.observability),
               "filter_mode": self.filter_mode}
        for name, value in (("temperature", self.temperature), ("score_floor", self.score_floor),
                            ("forgetting", self.forgetting)):
            if value is not None:
                out[name] = float(value)
        return out

    def stack(self, cfg, true_name: str, record: bool, bag_dir: Path) -> DemoStack:
        """The nodes this demo runs (the same description ``launch/demo.launch.py`` uses),
        with the simulator paused until every node is subscribed."""
        from gr_drl_ros.bags.record import DEFAULT_TOPICS

        return DemoStack(world=self.world, true_goal=true_name, candidate_goals=goals_of(cfg.goals),
                         seed=self.seed, real_time_factor=PAUSED_RTF, model=self.model or "",
                         agent_model=self.agent_model or "", agent=self.agent or "",
                         goal_tolerance=cfg.goal_tolerance,
                         recognizer=self.recognizer_parameters(), record=record, bag=str(bag_dir),
                         record_topics=tuple(DEFAULT_TOPICS))

    def observer(self) -> str:
        """How the recogniser observes, in words."""
        noise = "no noise" if self.noise == "none" else f"{self.noise} noise at {self.snr_db:g} dB"
        return f"observer: {noise}, observability {self.observability:g} ({self.filter_mode})"


def parse_args(argv: Optional[Sequence[str]]) -> DemoArgs:
    from gr_drl_ros.nodes.params import Flags, ParameterError
    from gr_drl_ros.nodes.recognizer_params import SPEC  # (imports torch: not at module level)

    ap = argparse.ArgumentParser(prog="demo", description="Live goal recognition demo: simulator, navigator, "
                                 "recogniser and recorder as separate ROS 2 processes; writes <out>/demo.png.")
    ap.add_argument("--world", default=DEFAULT_WORLD, help="shipped world name or YAML path (default: %(default)s)")
    ap.add_argument("--goal", default=None, help="true goal id (default: drawn with --seed)")
    ap.add_argument("--seed", type=int, default=0, help="seeds the true goal and the simulator (default: %(default)s)")
    ap.add_argument("--rate", type=float, default=2.0,
                    help="real-time factor of the simulator (default: %(default)s x real time)")
    ap.add_argument("--out", default="out/demo", help="output directory (default: %(default)s)")
    ap.add_argument("--no-record", action="store_true", help="do not record a bag")
    ap.add_argument("--timeout", type=float, default=120.0,
                    help="wall seconds of simulation (counted once every node is up) after which the demo "
                    "stops even if the goal is not reached (default: %(default)s)")
    ap.add_argument("--model", default=None, help="TD3 checkpoint for navigator and recogniser (default: shipped)")
    ap.add_argument("--agent-model", default=None, help="TD3 checkpoint the navigator drives with instead "
                    "(the recogniser keeps --model): an observed robot that is not the recogniser's policy")
    ap.add_argument("--agent", default=None, help="drive with an agent of the evaluation's zoo instead of a "
                    "policy: planner, dwa or teleop, with optional :key=value,... (docs/evaluation.md)")
    # the recogniser's settings: recognizer_node's parameters, so the same defaults and refusals
    flags = Flags(ap)
    flags.add(SPEC["temperature"], default=None, help="the recogniser's temperature (default: its own)")
    flags.add(SPEC["score_floor"], default=None, help="the recogniser's score_floor (default: its own)")
    flags.add(SPEC["forgetting"], default=None, help="the recogniser's forgetting (default: its own)")
    ap.add_argument("--domain-id", type=int, default=None, help="ROS_DOMAIN_ID (default: a free one)")
    flags.add(SPEC["noise"], help="observation noise the recogniser sees")
    flags.add(SPEC["snr_db"], help="SNR of that noise in dB")
    flags.add(SPEC["observability"], help="fraction of observations the recogniser gets")
    flags.add(SPEC["filter_mode"], help="how observations go missing")
    a = ap.parse_args(argv)
    try:
        flags.check(a)
    except ParameterError as e:
        ap.error(str(e))
    if not (math.isfinite(a.rate) and 0 < a.rate <= 100):
        ap.error(f"--rate must be in (0, 100], got {a.rate}")
    if not (math.isfinite(a.timeout) and a.timeout > 0):
        ap.error(f"--timeout must be > 0, got {a.timeout}")
    if a.seed < 0:
        ap.error(f"--seed must be >= 0, got {a.seed}")
    if a.domain_id is not None and not 0 <= a.domain_id <= 232:
        ap.error(f"--domain-id must be in 0..232, got {a.domain_id}")
    if a.agent is not None:
        from gr_drl_ros.evaluation.zoo_navigator import check_navigator_agent

        if a.agent_model:
            ap.error("--agent and --agent-model both say what the robot drives with: give one")
        try:
            check_navigator_agent(a.agent)
        except ValueError as e:
            ap.error(f"--agent: {e}")
    return DemoArgs(a.world, a.goal, a.seed, a.rate, Path(a.out), not a.no_record, a.timeout, a.model, a.domain_id,
                    a.noise, a.snr_db, a.observability, a.filter_mode, a.agent_model, a.agent, a.temperature,
                    a.score_floor, a.forgetting)


def _world_and_goal(args: DemoArgs):
    """(world config, true goal id), or raises ValueError / WorldConfigError naming the problem."""
    from sim_bridge.world_config import load_world

    cfg = load_world(args.world)
    names = [g.name for g in cfg.goals]
    if not names:
        raise ValueError(f"world '{cfg.name}' has no goals to recognise")
    return cfg, pick_goal(names, args.goal, args.seed)


def _fresh_dirs(out: Path) -> tuple[Path, Path]:
    """``<out>/logs`` (emptied) and ``<out>/bag`` (its path; the recorder creates it)."""
    out.mkdir(parents=True, exist_ok=True)
    logs = out / "logs"
    shutil.rmtree(logs, ignore_errors=True)
    logs.mkdir()
    (logs / "ros").mkdir()
    return logs, out / "bag"


def _join_domain(args: DemoArgs, logs: Path) -> tuple[int, Optional[Path], dict]:
    """(ROS domain id, its lock file or None, the children's environment); this process joins
    the same domain, on the loopback only."""
    lock = None
    if args.domain_id is None:
        domain, lock = allocate_domain_id()
    else:
        domain = args.domain_id
    env = child_env(domain, logs / "ros")
    for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_LOG_DIR", "AMENT_PREFIX_PATH"):
        os.environ[k] = env[k]
    return domain, lock, env


def _announce(args: DemoArgs, cfg, true_name: str, domain: int) -> None:
    true_goal = cfg.goal_by_name(true_name)
    print(f"demo: world {cfg.name}, true goal {true_name} ({true_goal.x:.1f}, {true_goal.y:.1f}), seed {args.seed}, "
          f"x{args.rate:g} real time, ROS_DOMAIN_ID={domain}, output {args.out}/", flush=True)
    print(f"demo: {args.observer()}", flush=True)
    if args.agent_model or args.agent:
        print(f"demo: the robot drives with {args.agent_model or 'the zoo agent ' + args.agent}, the recogniser "
              f"scores with {args.model or 'the shipped model'}", flush=True)


def _follow(state: "_DemoGraph", children: list[Child], args: DemoArgs, cfg, true_name: str) -> None:
    """Print the live line until the robot has been at the goal for :data:`GRACE_S` or the time
    limit passes (a line every 2 s of sim time when the output is not a terminal)."""
    deadline = time.time() + args.timeout
    reached_at = None
    tty = sys.stdout.isatty()
    last_print = 0.0
    last_printed_t = -math.inf
    while time.time() < deadline:
        state.spin(0.05)
        check_children(children)
        now = time.time()
        if state.estimate is not None and now - last_print > (0.1 if tty else 0.0):
            t, names, probs = state.estimate
            shown = state.published_goal or true_name  # the navigator's true_goal/name once heard
            if tty:
                sys.stdout.write("\r\033[K" + format_line(t, names, probs, shown))
                sys.stdout.flush()
                last_print = now
            elif t - last_printed_t >= 2.0:
                print(format_line(t, names, probs, shown), flush=True)
                last_printed_t, last_print = t, now
        if reached_at is None and state.distance_to_goal() < cfg.goal_tolerance:
            reached_at = now
            state.reached_t = state.pose_t
        if reached_at is not None and now - reached_at > GRACE_S:
            break
    if tty and state.estimate is not None:
        sys.stdout.write("\n")
    if reached_at is None:
        print(f"demo: time limit of {args.timeout:g} s reached; the robot is "
              f"{state.distance_to_goal():.2f} m from {true_name}", flush=True)
    else:
        print(f"demo: the robot reached {true_name} at t={state.reached_t:.1f} s", flush=True)


def _write_outputs(state: "_DemoGraph", cfg, true_name: str, out: Path, bag_dir: Optional[Path], logs: Path) -> None:
    """``posteriors.csv``, ``demo.png`` and the summary line."""
    traj = np.array(state.trajectory, dtype=float).reshape(-1, 4)
    duration = state.reached_t if state.reached_t is not None else (state.pose_t or 0.0)
    summary = summarise(state.log, true_name, state.reached_t is not None, duration)
    state.log.write_csv(out / "posteriors.csv", true_name)
    plot(cfg, traj[:, 1:], state.scan, state.log, true_name, summary, out / "demo.png")
    print(f"demo: wrote {out / 'demo.png'}, {out / 'posteriors.csv'}"
          + (f", {bag_dir}/" if bag_dir is not None and bag_dir.exists() else "") + f", logs in {logs}/")
    for line in _own_actor_notes(logs / "recognizer_node.log"):
        print(f"demo: recognizer_node: {line}")
    print(summary.line(), flush=True)


def _own_actor_notes(log: Path) -> list[str]:
    """What the recogniser's own-actor check said, from its log (none if the log is missing)."""
    try:
        text = log.read_text(errors="replace")
    except OSError:
        return []
    return [line[line.index("own-actor check:"):] for line in text.splitlines() if "own-actor check:" in line]


def _start_and_follow(state: "_DemoGraph", stack: DemoStack, children: list[Child], args: DemoArgs, cfg,
                      true_name: str) -> None:
    """Wait until every node is up, unpause the simulator and follow the run."""
    t0 = time.time()
    state.wait_ready(stack.nodes(), children, STARTUP_TIMEOUT_S)
    print(f"demo: all nodes up after {time.time() - t0:.1f} s; starting the simulation", flush=True)
    state.set_sim_rate(args.rate, children)
    _follow(state, children, args, cfg, true_name)


def run(args: DemoArgs) -> int:
    """The demo; returns the exit code (0 finished, 1 a node died or did not come up, 2 bad input)."""
    from sim_bridge.world_config import WorldConfigError

    try:
        cfg, true_name = _world_and_goal(args)
    except (WorldConfigError, ValueError) as e:
        print(f"demo: error: {e}", file=sys.stderr)
        return 2
    logs, bag_dir = _fresh_dirs(args.out)
    domain, lock, env = _join_domain(args, logs)
    if args.record and bag_dir.exists():
        shutil.rmtree(bag_dir)
    stack = args.stack(cfg, true_name, args.record, bag_dir)
    _announce(args, cfg, true_name, domain)

    import rclpy
    from rclpy.context import Context
    from rclpy.signals import SignalHandlerOptions

    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain, signal_handler_options=SignalHandlerOptions.NO)
    children: list[Child] = []
    code = 0
    state = None
    interrupted = False
    try:
        start_children(stack, children, env, logs)
        state = _DemoGraph(ctx, cfg, true_name)
        _start_and_follow(state, stack, children, args, cfg, true_name)
    except ChildDied as e:
        print(f"\ndemo: error: {e}; the last lines of its log ({e.child.log_path}):\n{e.child.tail()}",
              file=sys.stderr, flush=True)
        code = 1
    except KeyboardInterrupt:
        print("\ndemo: interrupted; stopping the nodes", flush=True)
        interrupted = True
    except RuntimeError as e:  # startup timeouts, refused parameters
        print(f"\ndemo: error: {e}", file=sys.stderr, flush=True)
        code = 1
    finally:
        stop_children(children, warn=code == 0 and not interrupted)
        if state is not None:
            state.destroy()
        rclpy.try_shutdown(context=ctx)
        if lock is not None:
            lock.unlink(missing_ok=True)
    if state is None:
        return code or 1
    _write_outputs(state, cfg, true_name, args.out, bag_dir if args.record else None, logs)
    return code


class _DemoGraph:
    """The demo's own node: listens to goal_estimate, odom, true_goal; starts the simulation."""

    def __init__(self, ctx, cfg, true_name: str):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import PoseStamped
        from nav_msgs.msg import Odometry
        from rclpy.executors import SingleThreadedExecutor
        from sensor_msgs.msg import JointState, LaserScan
        from std_msgs.msg import String

        from gr_drl_ros.nodes import qos
        from gr_drl_ros.nodes.conversions import odom_pose, scan_ranges, stamp_to_sec
        from gr_drl_ros.nodes.recognizer_inputs import matched_inputs

        self.node = rclpy.create_node("demo", context=ctx)
        self.ex = SingleThreadedExecutor(context=ctx)
        self.ex.add_node(self.node)
        self.cfg = cfg
        g = cfg.goal_by_name(true_name)
        self.goal_xy = (g.x, g.y)
        self.true_name = true_name
        self.log = PosteriorLog()
        self.estimate = None
        self.trajectory: list = []  #: (t, x, y, yaw) per odom
        self.scan: Optional[np.ndarray] = None  #: the last scan's ranges
        self.pose_t: Optional[float] = None
        self.reached_t: Optional[float] = None
        self.published_goal = None

        def on_estimate(m: JointState) -> None:
            probs = list(m.position)
            if len(probs) != len(m.name) or not probs:
                return
            t = stamp_to_sec(m.header.stamp)
            self.log.add(t, list(m.name), probs)
            self.estimate = (t, list(m.name), probs)

        def on_odom(m: Odometry) -> None:
            t = stamp_to_sec(m.header.stamp)
            self.trajectory.append((t, *odom_pose(m)))
            self.pose_t = t

        def on_scan(m: LaserScan) -> None:
            self.scan = scan_ranges(m)

        def on_true_goal(m: PoseStamped) -> None:
            self.goal_xy = (m.pose.position.x, m.pose.position.y)

        def on_true_name(m: String) -> None:
            self.published_goal = m.data

        def on_diagnostics(m: DiagnosticArray) -> None:
            for status in m.status:
                if status.name.endswith("recognizer_node: goal recognition"):
                    self.recognizer_matched = matched_inputs(status.values)

        self.recognizer_matched: Optional[dict] = None  #: {input topic: matched publishers}, diagnostics
        self.node.create_subscription(DiagnosticArray, qos.DIAGNOSTICS, on_diagnostics, qos.RELIABLE_QOS)
        self.node.create_subscription(JointState, qos.GOAL_ESTIMATE, on_estimate, qos.RELIABLE_QOS)
        self.node.create_subscription(Odometry, qos.ODOM, on_odom, qos.RELIABLE_QOS)
        self.node.create_subscription(LaserScan, qos.SCAN, on_scan, qos.SENSOR_QOS)
        self.node.create_subscription(PoseStamped, qos.TRUE_GOAL, on_true_goal, qos.LATCHED_QOS)
        self.node.create_subscription(String, qos.TRUE_GOAL_NAME, on_true_name, qos.LATCHED_QOS)
        self._scan_topic = qos.SCAN

    def spin(self, timeout: float) -> None:
        self.ex.spin_once(timeout_sec=timeout)

    def distance_to_goal(self) -> float:
        if not self.trajectory:
            return math.inf
        _, x, y, _ = self.trajectory[-1]
        return math.hypot(x - self.goal_xy[0], y - self.goal_xy[1])

    def _missing_subscriptions(self, specs: Sequence[NodeSpec]) -> list[str]:
        """``node: topic`` for every subscription of the stack not yet seen in the graph."""
        missing = []
        for spec in specs:
            for topic in spec.subscribes:
                name = self.node.resolve_topic_name(topic)
                subscribers = {i.node_name for i in self.node.get_subscriptions_info_by_topic(name)}
                if spec.name not in subscribers:
                    missing.append(f"{spec.name}: {topic}")
        return missing

    def wait_ready(self, specs: Sequence[NodeSpec], children: list[Child], timeout: float) -> None:
        """Until every node of the stack is subscribed to every topic it needs, the simulator
        publishes the scan, the recogniser's ``goal_estimate`` publisher is seen and the
        recogniser's diagnostics say each of its sensor and command inputs has matched a
        publisher (the graph lists endpoints before the middleware has matched them; a
        simulation started then drives the first seconds past the recogniser)."""
        from gr_drl_ros.nodes import qos

        deadline = time.time() + timeout
        scan = self.node.resolve_topic_name(self._scan_topic)
        missing: list[str] = []
        while time.time() < deadline:
            self.spin(0.1)
            check_children(children)
            missing = self._missing_subscriptions(specs)
            if not self.node.get_publishers_info_by_topic(scan):
                missing.append("sim_node: publishing scan")
            if self.node.count_publishers(qos.GOAL_ESTIMATE) == 0:
                missing.append("recognizer_node: publishing goal_estimate")
            missing += self._unmatched_inputs()
            if not missing:
                return
        raise RuntimeError(f"nodes not up after {timeout:g} s: {', '.join(missing)}")

    def _unmatched_inputs(self) -> list[str]:
        from gr_drl_ros.nodes.recognizer_inputs import unmatched_required

        if self.recognizer_matched is None:
            return ["recognizer_node: diagnostics"]
        return [f"recognizer_node: a publisher matched on {topic}"
                for topic in unmatched_required(self.recognizer_matched)]

    def set_sim_rate(self, rate: float, children: list[Child]) -> None:
        """Unpause the simulator: set its real_time_factor parameter."""
        from rclpy.parameter import Parameter
        from rclpy.parameter_client import AsyncParameterClient

        client = AsyncParameterClient(self.node, "sim_node")
        deadline = time.time() + 30.0
        while not client.services_are_ready() and time.time() < deadline:
            self.spin(0.1)
            check_children(children)
        fut = client.set_parameters([Parameter("real_time_factor", value=float(rate))])
        while not fut.done() and time.time() < deadline:
            self.spin(0.1)
            check_children(children)
        if not fut.done():
            raise RuntimeError("sim_node did not answer the set-parameters request")
        res = fut.result().results[0]
        if not res.successful:
            raise RuntimeError(f"sim_node refused real_time_factor={rate}: {res.reason}")

    def destroy(self) -> None:
        self.ex.shutdown()
        self.node.destroy_node()


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Entry point of the ``demo`` executable."""
    return run(parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
