"""Shared helpers for tests that run real ROS 2 nodes over DDS on the loopback.

- :func:`allocate_domain_id` (from :mod:`gr_drl_ros.nodes.domain_ids`) hands out a ROS_DOMAIN_ID no
  other concurrent test run, demo or benchmark holds, so they never cross-talk.
- :func:`ros_env` builds the environment for child processes: loopback discovery, the
  domain id, a log dir, the venv on PATH and in AMENT_PREFIX_PATH.
- :class:`NodeProcess` starts an executable from the venv as its own process group and
  stops it with SIGINT (as Ctrl-C would), collecting its output.
- :func:`spin_until` spins an rclpy node until a predicate holds or a deadline passes.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Callable, Optional

from gr_drl_ros.nodes.process import default_signal_handling
from gr_drl_ros.nodes.domain_ids import allocate_domain_id  # noqa: F401  (re-exported for conftest)

REPO = Path(__file__).resolve().parents[1]
VENV_BIN = Path(sys.executable).parent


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
