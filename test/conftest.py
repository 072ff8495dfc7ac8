"""Fixtures shared by the test suite.

``ros`` gives a test its own ROS_DOMAIN_ID, a log dir, an initialised rclpy context in the
test process (loopback discovery) and a ``start(exe, *args)`` that runs venv executables as
separate processes in the same domain; everything is stopped at teardown.

``ros_tools`` gives the ROS 2 command line tools, launch and colcon (``find_ros_tools``: a
sourced ROS 2 install's, else the venv's); without them the tests that need them are skipped
with the reason in one line, except under ``CI=true``, where they fail.
"""

from __future__ import annotations

import os
import sys
from dataclasses import dataclass, field
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"

from ros_helpers import NodeProcess, allocate_domain_id, find_ros_tools, ros_env  # noqa: E402

# The fuzz suites explore new inputs on every local run (and keep what fails in .hypothesis/);
# under CI=true they run a fixed sequence, so that a submission is judged on what it changed,
# and a defect found locally is turned into an explicit example test.
from hypothesis import settings as _hypothesis_settings  # noqa: E402

_hypothesis_settings.register_profile("ci", derandomize=True, print_blob=True)
if os.environ.get("CI", "").lower() == "true":
    _hypothesis_settings.load_profile("ci")


@dataclass
class RosFixture:
    domain_id: int
    env: dict
    tmp: Path
    context: object
    procs: list = field(default_factory=list)

    def start(self, exe, *args: str, name: str | None = None) -> NodeProcess:
        """Start a venv executable (or argv list) in this test's domain."""
        label = name or (exe if isinstance(exe, str) else Path(exe[0]).name)
        p = NodeProcess(exe, list(args), self.env, self.tmp / f"{label}-{len(self.procs)}.log")
        self.procs.append(p)
        return p


@pytest.fixture(scope="session")
def ros_tools():
    """The ROS 2 tools for the tests that run ``ros2``/``ros2 launch``/``colcon``: skipped
    without them, failed under CI (CI=true), where they are required."""
    tools = find_ros_tools()
    if not tools.found:
        if os.environ.get("CI", "").lower() == "true":
            pytest.fail(f"CI=true requires the ROS 2 tools: {tools.origin}", pytrace=False)
        pytest.skip(tools.origin)
    return tools


@pytest.fixture
def ros(tmp_path):
    import rclpy
    from rclpy.context import Context

    domain, lock = allocate_domain_id()
    log_dir = tmp_path / "ros_log"
    log_dir.mkdir()
    env = ros_env(domain, log_dir)
    os.environ["ROS_DOMAIN_ID"] = str(domain)
    os.environ["ROS_LOG_DIR"] = str(log_dir)
    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain)
    fx = RosFixture(domain, env, tmp_path, ctx)
    try:
        yield fx
    finally:
        for p in fx.procs:
            p.stop()
        _destroy_nodes(ctx)
        rclpy.try_shutdown(context=ctx)
        lock.unlink(missing_ok=True)


def _destroy_nodes(ctx) -> None:
    """Destroy every executor and node the test made on ``ctx``. Shutting a context down does not
    end its DDS participant while a node object is still alive (a reference cycle, a kept
    traceback): it would go on serving latched topics to a later test given the same domain id."""
    import gc

    from rclpy.executors import Executor
    from rclpy.node import Node

    # type(), not isinstance(): some torch objects warn when asked for their __class__
    objs = [o for o in gc.get_objects()
            if issubclass(type(o), (Executor, Node)) and getattr(o, "_context", None) is ctx]
    for o in sorted(objs, key=lambda o: issubclass(type(o), Node)):  # executors first
        try:
            o.shutdown(timeout_sec=1.0) if issubclass(type(o), Executor) else o.destroy_node()
        except Exception:  # already destroyed
            pass


def pytest_terminal_summary(terminalreporter):
    """One line saying which ROS 2 tools the tool tests used, or why they were skipped."""
    tools = find_ros_tools()
    skipped = [r for r in terminalreporter.stats.get("skipped", []) if tools.origin in str(r.longrepr)]
    if skipped:
        terminalreporter.write_line(f"ROS 2 tool tests: {len(skipped)} skipped: {tools.origin}")
    elif tools.found:
        terminalreporter.write_line(f"ROS 2 tool tests: using {tools.origin}")


def pytest_collection_modifyitems(items):
    # any test using the ``ros`` fixture is a ROS test (deselect with -m "not ros")
    for item in items:
        if "ros" in getattr(item, "fixturenames", ()):
            item.add_marker(pytest.mark.ros)
