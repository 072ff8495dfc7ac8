"""The ``demo`` command's child processes: each node of the stack as its own process group in
the demo's ROS domain, its output in ``<out>/logs/<node>.log``, stopped as a Ctrl-C would (SIGINT,
then SIGTERM, then SIGKILL). No rclpy.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path
from typing import Optional

from gr_drl_ros.nodes.process import default_signal_handling
from gr_drl_ros.nodes.stack import DemoStack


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


def executable_argv(exe: str) -> list[str]:
    """argv prefix running the package's executable ``exe``: the script beside this Python (a
    venv), else its entry point's module (``python -m``), as installed by setup.py."""
    script = Path(sys.executable).parent / exe
    if script.exists():
        return [str(script)]
    from importlib.metadata import entry_points

    for ep in entry_points(group="console_scripts", name=exe):
        return [sys.executable, "-c", f"import sys; from {ep.module} import {ep.attr} as m; sys.exit(m())"]
    raise RuntimeError(f"executable {exe!r} is not installed (pip install -e . or colcon build)")


def config_dir() -> Optional[str]:
    """The package's ``config/`` directory (source checkout or install), or None."""
    from gr_drl_ros import paths

    found = paths.find_resource("config")
    return str(found) if found else None


class ChildDied(RuntimeError):
    def __init__(self, child: Child):
        super().__init__(f"{child.name} exited with code {child.proc.returncode}")
        self.child = child


def child_env(domain: int, log_dir: Path) -> dict:
    env = dict(os.environ)
    prefix = str(Path(sys.executable).parent.parent)
    ament = env.get("AMENT_PREFIX_PATH", "")
    env.update({"ROS_DOMAIN_ID": str(domain), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
                "ROS_LOG_DIR": str(log_dir), "PYTHONUNBUFFERED": "1", "RCUTILS_COLORIZED_OUTPUT": "0",
                "AMENT_PREFIX_PATH": ament if prefix in ament.split(":") else ":".join(p for p in (prefix, ament) if p)})
    return env


def check_children(children: list[Child]) -> None:
    for c in children:
        if not c.alive():
            raise ChildDied(c)


def stop_children(children: list[Child], warn: bool) -> None:
    """Stop the data first, the recorder last so the bag holds everything; with ``warn``, say
    which node did not exit cleanly."""
    order = sorted(children, key=lambda c: (c.name == "record_bag", c.name != "sim_node"))
    for c in order:
        was_alive = c.alive()
        rc = c.stop()
        if was_alive and rc not in (0, None) and warn:
            print(f"demo: warning: {c.name} did not shut down cleanly (exit code {rc}); "
                  f"see {c.log_path}", file=sys.stderr)


def start_children(stack: DemoStack, children: list[Child], env: dict, logs: Path) -> None:
    """Start every node of the stack, each params file from ``config/`` first; each is
    appended to ``children`` as it starts (the caller stops them)."""
    configs = config_dir()
    for spec in stack.nodes():
        children.append(Child(spec.name, executable_argv(spec.executable) + spec.argv(configs), env,
                              logs / f"{spec.name}.log"))
