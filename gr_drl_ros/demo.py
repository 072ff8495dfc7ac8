"""``demo``: the live demo (the README's main job, ``make demo``).

    demo [--world test_map_dynamic] [--goal G3] [--seed 0] [--rate 2.0] [--out out/demo]
         [--no-record] [--timeout 120] [--model PATH] [--agent-model PATH] [--domain-id N]
         [--noise gaussian --snr-db 10] [--observability 0.3] [--filter-mode failure]
         [--temperature T] [--score-floor F]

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
robot it watches; ``--temperature``/``--score-floor`` set those recogniser parameters (e.g.
from ``evaluate calibrate`` on bags of that robot).

The nodes and their settings come from :class:`gr_drl_ros.nodes.stack.DemoStack`, the same
description ``launch/demo.launch.py`` starts, each node's params file from ``config/`` first.
The simulator is started paused (a tiny real-time factor) and set to ``--rate`` once every
node is subscribed to every topic it needs, so neither the recogniser nor the bag misses the
first steps.

Exit codes: 0 when the run finished (goal reached or timeout), 1 when a child process died
(the tail of its log is shown), 2 on bad arguments.
"""

from __future__ import annotations

import argparse
import csv
import math
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional, Sequence

import numpy as np

# the domain-id lock files are shared with the test suite's allocator, so demo runs and test
# runs on one machine never pick the same domain
from gr_drl_ros.nodes.domain_ids import allocate_domain_id
from gr_drl_ros.nodes.process import default_signal_handling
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


def format_line(t: float, names: Sequence[str], probs: Sequence[float], true_name: Optional[str]) -> str:
    """The live terminal line: ``t=12.3s  G1 0.02 | G2 0.88* | ...   true=G2`` (* = argmax)."""
    best = int(np.argmax(probs)) if len(probs) else -1
    cells = [f"{n} {p:.2f}{'*' if i == best else ''}" for i, (n, p) in enumerate(zip(names, probs))]
    return f"t={t:5.1f}s  " + " | ".join(cells) + f"   true={true_name or '?'}"


@dataclass
class PosteriorLog:
    """The estimates received, in arrival order: observation time, goal ids, posterior."""

    times: list = field(default_factory=list)
    names: list = field(default_factory=list)  #: goal ids in the order of first appearance
    rows: list = field(default_factory=list)  #: dict name -> probability, one per estimate

    def add(self, t: float, names: Sequence[str], probs: Sequence[float]) -> None:
        for n in names:
            if n not in self.names:
                self.names.append(n)
        self.times.append(float(t))
        self.rows.append({n: float(p) for n, p in zip(names, probs)})

    def matrix(self) -> np.ndarray:
        """(K, G) posteriors over :attr:`names`; NaN where a goal was not in that estimate."""
        return np.array([[r.get(n, math.nan) for n in self.names] for r in self.rows], dtype=float
                        ).reshape(len(self.rows), len(self.names))

    def write_csv(self, path: Path, true_name: Optional[str]) -> None:
        """``t,<goal ids...>,best,true`` one row per estimate (t = observation time in sim s)."""
        m = self.matrix()
        with open(path, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["t", *self.names, "best", "true"])
            for t, row in zip(self.times, m):
                best = self.names[int(np.nanargmax(row))] if np.any(np.isfinite(row)) else ""
                w.writerow([f"{t:.3f}", *("" if math.isnan(p) else f"{p:.6f}" for p in row), best,
                            true_name or ""])


@dataclass
class Summary:
    true_name: Optional[str]
    final_name: Optional[str]
    final_p: float
    recognition_s: float  #: sim seconds since the start, NaN if never
    recognition_frac: float
    convergence_s: float  #: sim seconds after which the argmax stays right, NaN if it ends wrong
    reached: bool
    duration_s: float  #: sim seconds from the start to the goal (or to the last estimate)
    estimates: int

    def line(self) -> str:
        rt = ("never" if math.isnan(self.recognition_s)
              else f"{self.recognition_s:.1f} s ({100 * self.recognition_frac:.0f}% of the trajectory)")
        fin = f"{self.final_name} (p={self.final_p:.2f})" if self.final_name else "none (no estimates)"
        verdict = ("correct" if self.final_name == self.true_name else "wrong") if self.final_name else "n/a"
        arrived = f"reached in {self.duration_s:.1f} s" if self.reached else "not reached"
        conv = "" if math.isnan(self.convergence_s) else f", right from {self.convergence_s:.1f} s on"
        return (f"summary: true goal {self.true_name} ({arrived}); final estimate {fin}, {verdict}; "
                f"recognised (3 consecutive updates right) at {rt}{conv}; {self.estimates} estimates")


def summarise(log: PosteriorLog, true_name: Optional[str], reached: bool, duration_s: float) -> Summary:
    """Final estimate and recognition time (:func:`gr_drl_ros.core.metrics.recognition_time`)."""
    from gr_drl_ros.core.metrics import Trace, convergence_point, recognition_time

    if not log.rows:
        return Summary(true_name, None, math.nan, math.nan, math.nan, math.nan, reached, duration_s, 0)
    m = np.nan_to_num(log.matrix(), nan=0.0)
    final = int(np.argmax(m[-1]))
    rec_s = rec_f = conv_s = math.nan
    dur = duration_s if duration_s > 0 else max(log.times[-1], 1e-9)
    if true_name in log.names:
        tr = Trace(np.asarray(log.times), m, log.names.index(true_name), dur)
        rec_s, rec_f = recognition_time(tr)
        conv_s, _ = convergence_point(tr)
    return Summary(true_name, log.names[final], float(m[-1, final]), rec_s, rec_f, conv_s, reached, dur,
                   len(log.rows))


def plot(cfg, trajectory: np.ndarray, scan: Optional[np.ndarray], log: PosteriorLog, true_name: Optional[str],
         summary: Summary, path: Path) -> None:
    """``path``: the map (left, drawn by :func:`sim_bridge.render.render_world`: obstacles, goals
    shaded by the final posterior, the trajectory, the robot and its last scan) and the
    posterior of each goal over time (right).

    Args:
        trajectory: (N, 3) x, y, yaw from ``odom``.
        scan: the last laser ranges, or None.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.image import imread

    from sim_bridge.render import render_world

    final = None
    if log.rows:
        final = {n: log.rows[-1].get(n, 0.0) for n in (g.name for g in cfg.goals)}
    pose = tuple(trajectory[-1]) if len(trajectory) else None
    if scan is not None and (pose is None or len(scan) != cfg.laser.beams):
        scan = None
    with tempfile.TemporaryDirectory() as d:
        map_png = render_world(cfg, Path(d) / "map.png", pose=pose, scan=scan,
                               trajectory=trajectory[:, :2] if len(trajectory) else None, goals=cfg.goals,
                               posterior=final, title=f"{cfg.name}: true goal {true_name}, final posterior")
        img = imread(map_png)

    fig = Figure(figsize=(14, 6.4), dpi=110)
    FigureCanvasAgg(fig)
    ax, bx = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1, 1.15]})
    ax.imshow(img)
    ax.axis("off")
    if log.rows:
        m = log.matrix()
        t = np.asarray(log.times)
        for i, n in enumerate(log.names):
            bx.plot(t, m[:, i], color=f"C{i % 10}", lw=3 if n == true_name else 1.4,
                    label=n + (" (true)" if n == true_name else ""))
        if not math.isnan(summary.recognition_s):
            bx.axvline(summary.recognition_s, color="k", ls=":", label=f"recognised at {summary.recognition_s:.1f} s")
        if not math.isnan(summary.convergence_s):
            bx.axvspan(summary.convergence_s, t[-1], color="C2", alpha=0.08, label="argmax right from here on")
        if summary.reached:
            bx.axvline(summary.duration_s, color="0.5", ls="--", label=f"goal reached at {summary.duration_s:.1f} s")
        bx.legend(fontsize=9)
    else:
        bx.text(0.5, 0.5, "no goal_estimate received", ha="center", va="center", transform=bx.transAxes)
    bx.set_ylim(-0.02, 1.02)
    bx.set_xlim(left=0.0)
    bx.set_xlabel("sim time (s)")
    bx.set_ylabel("P(goal | observations)")
    bx.set_title("goal_estimate: posterior of each candidate goal")
    bx.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path)


# ---- child processes -------------------------------------------------------------------------


class Child:
    """One node of the demo as its own process group, output to ``<logs>/<name>.log``."""

    def __init__(self, name: str, argv: list[str], env: dict, log_path: Path):
        self.name, self.argv, self.log_path = name, argv, log_path
        self._log = open(log_path, "wb")
        self.proc = subprocess.Popen(argv, env=env, stdout=self._log, stderr=subprocess.STDOUT,
                                     stdin=subprocess.DEVNULL, start_new_session=True,
                                     preexec_fn=default_signal_handling)

    def alive(self) -> bool:
        return self.proc.poll() is None

    def tail(self, n: int = 15) -> str:
        self._log.flush()
        lines = self.log_path.read_text(errors="replace").splitlines()
        return "\n".join("    " + ln for ln in lines[-n:])

    def stop(self, timeout: float = 15.0) -> Optional[int]:
        """SIGINT (as Ctrl-C), then SIGTERM, then SIGKILL; returns the exit code."""
        for sig, wait in ((signal.SIGINT, timeout), (signal.SIGTERM, 5.0), (signal.SIGKILL, 5.0)):
            if self.proc.poll() is not None:
                break
            try:
                os.killpg(self.proc.pid, sig)
            except ProcessLookupError:
                break
            try:
                self.proc.wait(wait)
            except subprocess.TimeoutExpired:
                continue
        self._log.close()
        return self.proc.returncode


def _executable(exe: str) -> list[str]:
    """argv prefix running the package's executable ``exe``: the script beside this Python (a
    venv), else its entry point's module (``python -m``), as installed by setup.py."""
    script = Path(sys.executable).parent / exe
    if script.exists():
        return [str(script)]
    from importlib.metadata import entry_points

    for ep in entry_points(group="console_scripts", name=exe):
        return [sys.executable, "-c", f"import sys; from {ep.module} import {ep.attr} as m; sys.exit(m())"]
    raise RuntimeError(f"executable {exe!r} is not installed (pip install -e . or colcon build)")


def _config_dir() -> Optional[str]:
    """The package's ``config/`` directory (source checkout or install), or None."""
    from gr_drl_ros import paths

    found = paths.find_resource("config")
    return str(found) if found else None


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
    temperature: Optional[float] = None
    score_floor: Optional[float] = None

    def recognizer_parameters(self) -> dict:
        """``recognizer_node`` parameters: the observation filters, and the temperature and
        score floor when given."""
        out = {"noise": self.noise, "snr_db": float(self.snr_db), "observability": float(self.observability),
               "filter_mode": self.filter_mode}
        for name, value in (("temperature", self.temperature), ("score_floor", self.score_floor)):
            if value is not None:
                out[name] = float(value)
        return out

    def stack(self, cfg, true_name: str, record: bool, bag_dir: Path) -> DemoStack:
        """The nodes this demo runs (the same description ``launch/demo.launch.py`` uses),
        with the simulator paused until every node is subscribed."""
        from gr_drl_ros.bags.record import DEFAULT_TOPICS

        return DemoStack(world=self.world, true_goal=true_name, candidate_goals=goals_of(cfg.goals),
                         seed=self.seed, real_time_factor=PAUSED_RTF, model=self.model or "",
                         agent_model=self.agent_model or "", goal_tolerance=cfg.goal_tolerance,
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
    # the recogniser's settings: recognizer_node's parameters, so the same defaults and refusals
    flags = Flags(ap)
    flags.add(SPEC["temperature"], default=None, help="the recogniser's temperature (default: its own)")
    flags.add(SPEC["score_floor"], default=None, help="the recogniser's score_floor (default: its own)")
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
    return DemoArgs(a.world, a.goal, a.seed, a.rate, Path(a.out), not a.no_record, a.timeout, a.model, a.domain_id,
                    a.noise, a.snr_db, a.observability, a.filter_mode, a.agent_model, a.temperature, a.score_floor)


class ChildDied(RuntimeError):
    def __init__(self, child: Child):
        super().__init__(f"{child.name} exited with code {child.proc.returncode}")
        self.child = child


def _child_env(domain: int, log_dir: Path) -> dict:
    env = dict(os.environ)
    prefix = str(Path(sys.executable).parent.parent)
    ament = env.get("AMENT_PREFIX_PATH", "")
    env.update({"ROS_DOMAIN_ID": str(domain), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
                "ROS_LOG_DIR": str(log_dir), "PYTHONUNBUFFERED": "1", "RCUTILS_COLORIZED_OUTPUT": "0",
                "AMENT_PREFIX_PATH": ament if prefix in ament.split(":") else ":".join(p for p in (prefix, ament) if p)})
    return env


def run(args: DemoArgs) -> int:
    """The demo; returns the exit code."""
    from sim_bridge.world_config import WorldConfigError, load_world

    try:
        cfg = load_world(args.world)
        names = [g.name for g in cfg.goals]
        if not names:
            raise ValueError(f"world '{cfg.name}' has no goals to recognise")
        true_name = pick_goal(names, args.goal, args.seed)
    except (WorldConfigError, ValueError) as e:
        print(f"demo: error: {e}", file=sys.stderr)
        return 2
    true_goal = cfg.goal_by_name(true_name)

    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    logs = out / "logs"
    shutil.rmtree(logs, ignore_errors=True)
    logs.mkdir()
    bag_dir = out / "bag"

    lock = None
    if args.domain_id is None:
        domain, lock = allocate_domain_id()
    else:
        domain = args.domain_id
    env = _child_env(domain, logs / "ros")
    (logs / "ros").mkdir()
    # this process joins the same domain, on the loopback only
    for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_LOG_DIR", "AMENT_PREFIX_PATH"):
        os.environ[k] = env[k]

    record = args.record
    if record and bag_dir.exists():
        shutil.rmtree(bag_dir)
    stack = args.stack(cfg, true_name, record, bag_dir)
    print(f"demo: world {cfg.name}, true goal {true_name} ({true_goal.x:.1f}, {true_goal.y:.1f}), seed {args.seed}, "
          f"x{args.rate:g} real time, ROS_DOMAIN_ID={domain}, output {out}/", flush=True)
    print(f"demo: {args.observer()}", flush=True)
    if args.agent_model:
        print(f"demo: the robot drives with {args.agent_model}, the recogniser scores with "
              f"{args.model or 'the shipped model'}", flush=True)

    import rclpy
    from rclpy.context import Context
    from rclpy.signals import SignalHandlerOptions

    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain, signal_handler_options=SignalHandlerOptions.NO)
    children: list[Child] = []
    code = 0
    state = None
    interrupted = False
    config_dir = _config_dir()
    try:
        for spec in stack.nodes():
            children.append(Child(spec.name, _executable(spec.executable) + spec.argv(config_dir), env,
                                  logs / f"{spec.name}.log"))

        state = _DemoGraph(ctx, cfg, true_name)
        t0 = time.time()
        state.wait_ready(stack.nodes(), children, STARTUP_TIMEOUT_S)
        print(f"demo: all nodes up after {time.time() - t0:.1f} s; starting the simulation", flush=True)
        state.set_sim_rate(args.rate, children)

        deadline = time.time() + args.timeout
        reached_at = None
        tty = sys.stdout.isatty()
        last_print = 0.0
        last_printed_t = -math.inf
        while time.time() < deadline:
            state.spin(0.05)
            _check_children(children)
            now = time.time()
            if state.estimate is not None and now - last_print > (0.1 if tty else 0.0):
                t, ns, ps = state.estimate
                shown = state.published_goal or true_name  # the navigator's true_goal/name once heard
                if tty:
                    sys.stdout.write("\r\033[K" + format_line(t, ns, ps, shown))
                    sys.stdout.flush()
                    last_print = now
                elif t - last_printed_t >= 2.0:  # a line every 2 s of sim time in a log
                    print(format_line(t, ns, ps, shown), flush=True)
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
        # stop the data first, the recorder last so the bag holds everything
        order = sorted(children, key=lambda c: (c.name == "record_bag", c.name != "sim_node"))
        for c in order:
            was_alive = c.alive()
            rc = c.stop()
            if was_alive and rc not in (0, None) and code == 0 and not interrupted:
                print(f"demo: warning: {c.name} did not shut down cleanly (exit code {rc}); "
                      f"see {c.log_path}", file=sys.stderr)
        if state is not None:
            state.destroy()
        rclpy.try_shutdown(context=ctx)
        if lock is not None:
            lock.unlink(missing_ok=True)

    if state is None:
        return code or 1
    traj = np.array(state.trajectory, dtype=float).reshape(-1, 4)
    duration = state.reached_t if state.reached_t is not None else (state.pose_t or 0.0)
    summary = summarise(state.log, true_name, state.reached_t is not None, duration)
    state.log.write_csv(out / "posteriors.csv", true_name)
    plot(cfg, traj[:, 1:], state.scan, state.log, true_name, summary, out / "demo.png")
    print(f"demo: wrote {out / 'demo.png'}, {out / 'posteriors.csv'}"
          + (f", {bag_dir}/" if record and bag_dir.exists() else "") + f", logs in {logs}/")
    print(summary.line(), flush=True)
    return code


def _check_children(children: list[Child]) -> None:
    for c in children:
        if not c.alive():
            raise ChildDied(c)


class _DemoGraph:
    """The demo's own node: listens to goal_estimate, odom, true_goal; starts the simulation."""

    def __init__(self, ctx, cfg, true_name: str):
        import rclpy
        from geometry_msgs.msg import PoseStamped
        from nav_msgs.msg import Odometry
        from rclpy.executors import SingleThreadedExecutor
        from sensor_msgs.msg import JointState, LaserScan
        from std_msgs.msg import String

        from gr_drl_ros.nodes import qos
        from gr_drl_ros.nodes.conversions import odom_pose, scan_ranges, stamp_to_sec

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
        publishes the scan and the recogniser's ``goal_estimate`` publisher is seen."""
        from gr_drl_ros.nodes import qos

        deadline = time.time() + timeout
        scan = self.node.resolve_topic_name(self._scan_topic)
        missing: list[str] = []
        while time.time() < deadline:
            self.spin(0.1)
            _check_children(children)
            missing = self._missing_subscriptions(specs)
            if not self.node.get_publishers_info_by_topic(scan):
                missing.append("sim_node: publishing scan")
            if self.node.count_publishers(qos.GOAL_ESTIMATE) == 0:
                missing.append("recognizer_node: publishing goal_estimate")
            if not missing:
                return
        raise RuntimeError(f"nodes not up after {timeout:g} s: {', '.join(missing)}")

    def set_sim_rate(self, rate: float, children: list[Child]) -> None:
        """Unpause the simulator: set its real_time_factor parameter."""
        from rclpy.parameter import Parameter
        from rclpy.parameter_client import AsyncParameterClient

        client = AsyncParameterClient(self.node, "sim_node")
        deadline = time.time() + 30.0
        while not client.services_are_ready() and time.time() < deadline:
            self.spin(0.1)
            _check_children(children)
        fut = client.set_parameters([Parameter("real_time_factor", value=float(rate))])
        while not fut.done() and time.time() < deadline:
            self.spin(0.1)
            _check_children(children)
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
