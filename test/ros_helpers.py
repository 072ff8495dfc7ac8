"""Shared helpers for tests that run real ROS 2 nodes over DDS on the loopback.

- :func:`allocate_domain_id` (from :mod:`gr_drl_ros.nodes.domain_ids`) hands out a ROS_DOMAIN_ID no
  other concurrent test run, demo or benchmark holds, so they never cross-talk.
- :func:`ros_env` builds the environment for child processes: loopback discovery, the
  domain id, a log dir, the venv on PATH and in AMENT_PREFIX_PATH.
- :class:`NodeProcess` starts an executable from the venv as its own process group and
  stops it with SIGINT (as Ctrl-C would), collecting its output.
- :func:`spin_until` spins an rclpy node until a predicate holds or a deadline passes.
- :func:`find_ros_tools` finds the ROS 2 command line tools, launch and colcon for the tests
  that need them: a sourced ROS 2 install's, else the venv's (``../shared/ros2cli``), else none.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path
from dataclasses import dataclass
from typing import Callable, Optional

from gr_drl_ros.nodes.process import default_signal_handling
from gr_drl_ros.nodes.domain_ids import allocate_domain_id  # noqa: F401  (re-exported for conftest)

REPO = Path(__file__).resolve().parents[1]
VENV_BIN = Path(sys.executable).parent


@dataclass(frozen=True)
class RosTools:
    """Where ``ros2`` and ``colcon`` come from, or why there are none."""

    ros2: Optional[str]
    colcon: Optional[str]
    origin: str  #: one line: whose tools these are, or why there are none

    @property
    def found(self) -> bool:
        return self.ros2 is not None and self.colcon is not None


def find_ros_tools(env: Optional[dict] = None) -> RosTools:
    """The ROS 2 command line tools (with launch) and colcon the tests use.

    A sourced ROS 2 install (``ROS_DISTRO`` set, ``ros2`` and ``colcon`` on ``PATH`` outside this
    venv) first, else the venv's (``make test`` installs them from ``../shared/ros2cli`` when that
    is there), else none, with the reason. The Makefile's ``ros2cli`` target decides the same way.
    """
    env = dict(os.environ if env is None else env)
    outside = os.pathsep.join(p for p in env.get("PATH", "").split(os.pathsep)
                              if p and Path(p).resolve() != VENV_BIN.resolve())
    distro = env.get("ROS_DISTRO", "")
    sys_ros2, sys_colcon = shutil.which("ros2", path=outside), shutil.which("colcon", path=outside)
    if distro and sys_ros2 and sys_colcon:
        return RosTools(sys_ros2, sys_colcon, f"the ROS 2 {distro} install's ({sys_ros2})")
    venv_ros2, venv_colcon = VENV_BIN / "ros2", VENV_BIN / "colcon"
    if venv_ros2.is_file() and venv_colcon.is_file():
        return RosTools(str(venv_ros2), str(venv_colcon), f"the venv's ({venv_ros2})")
    why = (f"no ROS 2 tools: no sourced ROS 2 install, no ros2/colcon in {VENV_BIN} "
           "(make test puts them there from ../shared/ros2cli)")
    return RosTools(None, None, why)


def ros_env(domain_id: int, log_dir: Path, extra: Optional[dict] = None) -> dict:
    """Environment for ROS child processes of a test."""
    env = dict(os.environ)
    prefix = str(VENV_BIN.parent)
    ament = env.get("AMENT_PREFIX_PATH", "")
    env.update({
        "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
        "ROS_DOMAIN_ID": str(domain_id),
        "ROS_LOG_DIR": str(log_dir),
        "PATH": f"{VENV_BIN}:{env.get('PATH', '')}",
        "AMENT_PREFIX_PATH": prefix if not ament else (ament if prefix in ament.split(":") else f"{prefix}:{ament}"),
        "PYTHONUNBUFFERED": "1",
        "RCUTILS_COLORIZED_OUTPUT": "0",
    })
    env.update(extra or {})
    return env


class NodeProcess:
    """An executable from the venv run as its own process group, output to a log file.

    Args:
        exe: executable name in the venv's bin (``sim_node``) or a full argv list.
        args: extra arguments (``--ros-args -p ...``).
        env: environment (from :func:`ros_env`).
        log_path: where stdout and stderr go.
    """

    def __init__(self, exe: str | list[str], args: list[str], env: dict, log_path: Path):
        argv = [str(VENV_BIN / exe)] if isinstance(exe, str) else list(exe)
        self.argv = argv + list(args)
        self.log_path = Path(log_path)
        self._log = open(self.log_path, "wb")
        self.proc = subprocess.Popen(self.argv, env=env, stdout=self._log, stderr=subprocess.STDOUT,
                                     start_new_session=True, cwd=str(REPO),
                                     preexec_fn=default_signal_handling)

    def alive(self) -> bool:
        return self.proc.poll() is None

    def output(self) -> str:
        if not self._log.closed:
            self._log.flush()
        return self.log_path.read_text(errors="replace")

    def stop(self, sig: int = signal.SIGINT, timeout: float = 10.0) -> int:
        """Signal the process group and wait; SIGKILL after ``timeout``. Returns the exit code."""
        if self.proc.poll() is None:
            try:
                os.killpg(self.proc.pid, sig)
            except ProcessLookupError:
                pass
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait(5)
        self._log.close()
        return self.proc.returncode

    def wait_for_output(self, text: str, timeout: float) -> bool:
        """Poll the log until ``text`` appears (or the process exits / the deadline passes)."""
        deadline = time.time() + timeout
        while time.time() < deadline:
            if text in self.output():
                return True
            if not self.alive():
                return text in self.output()
            time.sleep(0.1)
        return False


def spin_until(node, predicate: Callable[[], bool], timeout: float, executor=None) -> bool:
    """Spin ``node`` (or the executor) until ``predicate()`` is true or ``timeout`` seconds pass."""
    import rclpy

    deadline = time.time() + timeout
    while time.time() < deadline:
        if executor is not None:
            executor.spin_once(timeout_sec=0.05)
        else:
            rclpy.spin_once(node, timeout_sec=0.05)
        if predicate():
            return True
    return predicate()
