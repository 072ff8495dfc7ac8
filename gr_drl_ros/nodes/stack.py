"""The demo's stack of nodes, described once: which executables run, with which parameters and
remappings, and which topics each must subscribe to before the simulation may start.

``launch/demo.launch.py`` turns this description into ``launch_ros`` actions; the ``demo``
command (which needs no ``launch`` package) turns it into command lines. Both therefore start
the same nodes with the same settings. No rclpy, no launch.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from typing import Optional, Sequence

from gr_drl_ros.nodes import topics

from sim_bridge.world_config import DEFAULT_WORLD  # noqa: F401 (the stack's world when none is given)


@dataclass(frozen=True)
class NodeSpec:
    """One node of the stack.

    Attributes:
        name: node name (also the name of its params file's section and of its log).
        executable: the package's executable (the same under ``ros2 run`` and in the venv).
        parameters: parameter values set on top of the node's params file.
        remappings: (from, to) topic remappings.
        subscribes: relative topic names the node must be subscribed to before the simulation
            starts, so that it misses no message of the run.
        params_file: the name of the node's params file under ``config/`` ('' = none).
    """

    name: str
    executable: str
    parameters: dict = field(default_factory=dict)
    remappings: tuple = ()
    subscribes: tuple = ()
    params_file: str = ""

    def ros_args(self, config_dir: Optional[str] = None) -> list[str]:
        """``--ros-args [--params-file F] -r from:=to -p name:=value ...`` for a command line
        (``config_dir``: where the params files are; the parameters given here win over them)."""
        out = ["--ros-args"]
        if config_dir and self.params_file:
            out += ["--params-file", f"{config_dir}/{self.params_file}"]
        for src, dst in self.remappings:
            out += ["-r", f"{src}:={dst}"]
        for name, value in self.parameters.items():
            out += ["-p", f"{name}:={format_parameter(value)}"]
        return out

    def argv(self, config_dir: Optional[str] = None) -> list[str]:
        """The node's arguments after the executable."""
        return self.ros_args(config_dir)


def format_parameter(value) -> str:
    """A parameter value as ``-p name:=VALUE`` reads it back with the same type (YAML)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            return ".nan" if math.isnan(value) else (".inf" if value > 0 else "-.inf")
        text = repr(value)
        mantissa, _, exponent = text.partition("e")
        if "." not in mantissa:  # YAML 1.1 reads 1e-09 as a string, 1.0e-09 as a number
            mantissa += ".0"
        return mantissa + ("e" + exponent if exponent else "")
    if isinstance(value, str):
        # a JSON string is a YAML string: quoted, so "1" or "true" stays a string
        return json.dumps(value)
    if isinstance(value, (list, tuple)):
        return "[" + ",".join(format_parameter(v) for v in value) + "]"
    raise TypeError(f"parameter value {value!r} of type {type(value).__name__} has no command-line form")


@dataclass(frozen=True)
class DemoStack:
    """What the demo runs: the settings a user chooses.

    Attributes:
        world: world of the simulator and the navigator (shipped name or YAML path).
        true_goal: the navigator's goal id.
        candidate_goals: the recogniser's candidate goals as (id, x, y); empty = the recogniser's
            own default.
        seed: simulator seed.
        real_time_factor: the simulator's pace at start (the demo starts it paused).
        model: checkpoint of the recogniser ('' = shipped).
        agent_model: checkpoint the navigator drives with ('' = ``model``).
        agent: a zoo agent the navigator drives with instead of a policy (``planner``, ``dwa``,
            ``teleop``, with ``:key=value,...``; '' = the policy).
        goal_tolerance: the navigator's arrival distance (None = its default).
        recognizer: further recogniser parameters (filters, temperature, ...).
        record: whether ``record_bag`` runs; ``bag`` is its output directory ('' = its default).
        record_topics: the recorder's topics (empty = its params file's).
        record_use_sim_time: the recorder follows ``use_sim_time`` too. Off for the demo, which
            starts the simulator paused: the recorder's timers (graph polls, flushes) pace
            themselves by the node's clock, and a paused simulator's clock would keep it from
            subscribing at all. The launch file, whose simulator runs from the start, sets it.
        use_sim_time: navigator and recogniser follow the simulator's clock.
        clock_topic: the simulator's clock topic ('/clock', or a relative name per namespace).
        frame_prefix: prefix of every frame id ('robot1/' gives robot1/odom ...).
        stamped_cmd_vel: ``enable_stamped_cmd_vel`` of simulator, navigator and recogniser
            (None = their params files decide).
    """

    world: str = DEFAULT_WORLD
    true_goal: str = "G1"
    candidate_goals: tuple = ()
    seed: int = 0
    real_time_factor: float = 1.0
    model: str = ""
    agent_model: str = ""
    agent: str = ""
    goal_tolerance: Optional[float] = None
    recognizer: dict = field(default_factory=dict)
    record: bool = False
    bag: str = ""
    record_topics: tuple = ()
    record_use_sim_time: bool = False
    use_sim_time: bool = True
    clock_topic: str = "/clock"
    frame_prefix: str = ""
    stamped_cmd_vel: Optional[bool] = None

    def nodes(self) -> list[NodeSpec]:
        """The stack, recorder first (so it is subscribed before data flows), simulator next."""
        return [*([self._recorder()] if self.record else []), self._simulator(), self._navigator(),
                self._recognizer()]

    @property
    def _remappings(self) -> tuple:
        return (("/clock", self.clock_topic),) if self.clock_topic not in ("", "/clock") else ()

    @property
    def _frame(self) -> dict:
        """The frame of navigator and recogniser; without a prefix their params files decide."""
        return {"frame_id": f"{self.frame_prefix}odom"} if self.frame_prefix else {}

    @property
    def _stamped(self) -> dict:
        return {} if self.stamped_cmd_vel is None else {"enable_stamped_cmd_vel": bool(self.stamped_cmd_vel)}

    def _recorder(self) -> NodeSpec:
        params: dict = {"use_sim_time": self.use_sim_time and self.record_use_sim_time}
        if self.bag:
            params["output"] = self.bag
        if self.record_topics:
            params["topics"] = list(self.record_topics)
        return NodeSpec("record_bag", "record_bag", params, self._remappings,
                        subscribes=(topics.ODOM, topics.SCAN, topics.CMD_VEL), params_file="record.yaml")

    def _simulator(self) -> NodeSpec:
        params = {"world": self.world, "seed": int(self.seed), "real_time_factor": float(self.real_time_factor),
                  **self._stamped, "use_sim_time": False}  # the simulator owns the clock: it never follows one
        prefix = self.frame_prefix
        if prefix:
            params.update(odom_frame=f"{prefix}odom", base_frame=f"{prefix}base_link",
                          laser_frame=f"{prefix}base_scan")
        return NodeSpec("sim_node", "sim_node", params, self._remappings, subscribes=(topics.CMD_VEL,),
                        params_file="sim_node.yaml")

    def _navigator(self) -> NodeSpec:
        params = {"world": self.world, "goal_name": self.true_goal, **self._frame, **self._stamped,
                  "use_sim_time": self.use_sim_time}
        if self.goal_tolerance is not None:
            params["goal_tolerance"] = float(self.goal_tolerance)
        if self.agent_model or self.model:
            params["model"] = self.agent_model or self.model
        if self.agent:
            params["agent"] = self.agent
        return NodeSpec("navigator_node", "navigator_node", params, self._remappings,
                        subscribes=(topics.ODOM, topics.SCAN), params_file="navigator.yaml")

    def _recognizer(self) -> NodeSpec:
        params = {**self.recognizer, **self._frame, **self._stamped, "use_sim_time": self.use_sim_time}
        if self.candidate_goals:
            params["goals"] = [float(v) for _, x, y in self.candidate_goals for v in (x, y)]
            params["goal_ids"] = [str(name) for name, _, _ in self.candidate_goals]
        if self.model:
            params["model"] = self.model
        return NodeSpec("recognizer_node", "recognizer_node", params, self._remappings,
                        subscribes=(topics.ODOM, topics.SCAN, topics.CMD_VEL), params_file="recognizer.yaml")


def goals_of(world_goals: Sequence, names: Optional[Sequence[str]] = None) -> tuple:
    """(id, x, y) of the world's goals (``names``: only those, in that order)."""
    by_name = {g.name: g for g in world_goals}
    chosen = list(names) if names else list(by_name)
    missing = [n for n in chosen if n not in by_name]
    if missing:
        raise ValueError(f"candidate goals {missing} are not goals of the world (it has {list(by_name)})")
    if len(set(chosen)) != len(chosen):
        raise ValueError(f"candidate goals {chosen} name a goal twice")
    return tuple((n, float(by_name[n].x), float(by_name[n].y)) for n in chosen)
