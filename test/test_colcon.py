"""The package the ROS way: ``colcon build``, ``ros2 pkg executables``, ``ros2 run``.

Real tools only: a sourced ROS 2 install's ``ros2`` and colcon, else the upstream ros2cli and
colcon installed into the venv by ``../shared/ros2cli/install.sh`` (``make test`` does it);
without either the tests are skipped (failed under CI=true: the ``ros_tools`` fixture). One colcon build per test session,
shared with ``test_launch.py`` (the ``colcon_ws`` fixture is imported there): the repository is
copied into a temporary workspace (``<tmp>/src/gr_drl_ros``) so nothing is written into the
checkout, built with ``--build-base``/``--install-base``/``--log-base`` in the temp dir, and
every child process gets the ``ros`` fixture's environment (own ROS_DOMAIN_ID, LOCALHOST
discovery, own log dir) with the workspace's ``install/setup.bash`` sourced on top.

Stopping follows ``../shared/ros2cli/README.md``: ``ros2 run`` does not forward signals, so its
process group gets SIGINT; ``ros2 launch`` gets SIGINT on the launch process only (it forwards
it to its nodes); nothing here SIGTERMs ``ros2 launch``.
"""

from __future__ import annotations

import ast
import json
import os
import re
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import pytest

from ros_helpers import REPO, VENV_BIN, NodeProcess, find_ros_tools

PACKAGE = "gr_drl_ros"
TOOLS = find_ros_tools()
ROS2 = TOOLS.ros2 or "ros2"  #: (the tests that run it need the ``ros_tools`` fixture)
#: what is not part of the package source (kept out of the workspace copy)
_NOT_SOURCE = (".venv", ".git", "runs", "out", "build", "install", "log", "__pycache__",
               "*.egg-info", ".pytest_cache", "*.pyc")
#: variables that ``install/setup.bash`` may change; everything else stays the ``ros`` fixture's
_OVERLAY_VARS = ("PATH", "AMENT_PREFIX_PATH", "PYTHONPATH", "COLCON_PREFIX_PATH",
                 "LD_LIBRARY_PATH", "CMAKE_PREFIX_PATH", "PKG_CONFIG_PATH")


def setup_py_executables() -> dict[str, str]:
    """The ``EXECUTABLES`` dict of setup.py (read with ``ast``; importing setup.py runs setup())."""
    tree = ast.parse((REPO / "setup.py").read_text())
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(getattr(t, "id", None) == "EXECUTABLES" for t in node.targets):
            return ast.literal_eval(node.value)
    raise AssertionError("setup.py has no EXECUTABLES = {...}")


@dataclass
class ColconWorkspace:
    """A built colcon workspace holding a copy of this package."""

    root: Path
    install: Path
    overlay: dict  #: the variables ``install/setup.bash`` sets, to lay over a child's env
    build_log: str
    build_stderr: str  #: what ``colcon build`` wrote on stderr (nothing, for a clean build)

    @property
    def share(self) -> Path:
        return self.install / PACKAGE / "share" / PACKAGE

    def env(self, base: dict) -> dict:
        """``base`` (normally ``ros.env``) with the workspace sourced on top."""
        env = dict(base)
        env.update(self.overlay)
        return env


def _base_env() -> dict:
    """What ``. .venv/bin/ros2-env.sh`` gives: venv on PATH and in AMENT_PREFIX_PATH, LOCALHOST."""
    env = dict(os.environ)
    prefix = str(VENV_BIN.parent)
    env["PATH"] = f"{VENV_BIN}:{env.get('PATH', '')}"
    ament = [p for p in env.get("AMENT_PREFIX_PATH", "").split(":") if p]
    env["AMENT_PREFIX_PATH"] = ":".join([prefix] + [p for p in ament if p != prefix])
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    return env


@pytest.fixture(scope="session")
def colcon_ws(tmp_path_factory, ros_tools) -> ColconWorkspace:
    """``colcon build`` of a copy of the repository, once per test session."""
    root = tmp_path_factory.mktemp("colcon_ws")
    src = root / "src" / PACKAGE
    shutil.copytree(REPO, src, ignore=shutil.ignore_patterns(*_NOT_SOURCE), symlinks=True)
    env = _base_env()
    env["COLCON_HOME"] = str(root / "colcon_home")  # no user-level colcon defaults or mixins
    # byte-compiling stays on: with it off setuptools warns on stderr (the build is in tmp anyway)
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    cmd = [ros_tools.colcon, "--log-base", str(root / "log"), "build",
           "--base-paths", str(root / "src"),
           "--build-base", str(root / "build"), "--install-base", str(root / "install"),
           "--event-handlers", "console_direct+"]
    res = subprocess.run(cmd, cwd=root, env=env, capture_output=True, text=True, timeout=600)
    log = res.stdout + res.stderr
    assert res.returncode == 0, f"colcon build failed (rc {res.returncode}):\n{log[-6000:]}"
    assert re.search(r"Summary: 1 package finished", log), log[-3000:]
    # the variables install/setup.bash sets (colcon's scripts read unset variables: set +u)
    probe = subprocess.run(["bash", "-c", f"set +u; . '{root}/install/setup.bash' && env -0"],
                           env=env, capture_output=True, timeout=60)
    assert probe.returncode == 0, probe.stderr.decode(errors="replace")
    sourced = dict(kv.split("=", 1) for kv in probe.stdout.decode().split("\0") if "=" in kv)
    overlay = {k: sourced[k] for k in _OVERLAY_VARS if k in sourced and sourced[k] != env.get(k)}
    assert str(root / "install" / PACKAGE) in overlay.get("AMENT_PREFIX_PATH", ""), overlay
    return ColconWorkspace(root, root / "install", overlay, log, res.stderr)


# --- running the tools -------------------------------------------------------------------------

def ros2(env: dict, *args: str, timeout: float = 60.0) -> subprocess.CompletedProcess:
    """Run one ``ros2`` command to completion (stdout and stderr captured as text)."""
    return subprocess.run([ROS2, *args], env=env, capture_output=True, text=True, timeout=timeout,
                          cwd=str(Path(env.get("ROS_LOG_DIR", "/tmp"))))


def poll_ros2(env: dict, args: list[str], done, timeout: float, step_timeout: float = 60.0):
    """Repeat ``ros2 <args>`` until ``done(result)`` or the deadline; returns the last result.

    Graph queries race discovery (README caveat): one call may miss a remote node, so poll.
    """
    deadline = time.time() + timeout
    res = None
    while True:
        res = ros2(env, *args, timeout=step_timeout)
        if done(res) or time.time() > deadline:
            return res
        time.sleep(0.5)


def topic_list(env: dict, want: set[str], timeout: float = 60.0) -> set[str]:
    """Topics ``ros2 topic list`` shows, polled until all of ``want`` appear (or the deadline)."""
    res = poll_ros2(env, ["topic", "list", "--no-daemon", "--spin-time", "3"],
                    lambda r: want <= set(r.stdout.split()), timeout)
    return set(res.stdout.split())


def start_ros2_run(ros, ws: ColconWorkspace, exe: str, *args: str) -> NodeProcess:
    """``ros2 run gr_drl_ros <exe> <args>`` as its own process group (stopped by group SIGINT)."""
    p = NodeProcess([ROS2, "run", PACKAGE, exe, *args], [], ws.env(ros.env),
                    ros.tmp / f"ros2run-{exe}-{len(ros.procs)}.log")
    ros.procs.append(p)  # the fixture SIGINTs the group at teardown, as the README says
    return p


def group_cmdlines(pgid: int) -> list[str]:
    """Command lines of the live processes of a process group (from /proc)."""
    out = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            if os.getpgid(int(d.name)) == pgid:
                out.append((d / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace"))
        except (ProcessLookupError, PermissionError, FileNotFoundError):
            continue
    return out


# --- tests -------------------------------------------------------------------------------------

def test_colcon_build_installs_executables_and_share_data(colcon_ws, tmp_path):
    """The build is clean (nothing on stderr), lists every setup.py executable, and the colcon
    install finds its own data."""
    # a package's stderr (a setuptools deprecation, tests_require) makes colcon say "1 package
    # had stderr output" and shows up as a warning on every user's build. The one line allowed is
    # colcon's own about this test set-up: the venv is on AMENT_PREFIX_PATH without a setup script.
    stderr = [ln for ln in colcon_ws.build_stderr.splitlines()
              if ln.strip() and not re.search(r"WARNING:colcon\.colcon_ros\.prefix_path\.ament:The path "
                                              r"'[^']*' in the environment variable AMENT_PREFIX_PATH doesn't "
                                              r"contain any 'local_setup\.\*' files\.$", ln)]
    assert not stderr, "colcon build wrote on stderr:\n" + "\n".join(stderr)[-4000:]
    assert "had stderr output" not in colcon_ws.build_log, colcon_ws.build_log[-4000:]
    env = colcon_ws.env(_base_env())
    res = ros2(env, "pkg", "executables", PACKAGE)
    assert res.returncode == 0, res.stderr
    listed = {line.split()[1] for line in res.stdout.splitlines() if line.startswith(PACKAGE + " ")}
    expected = set(setup_py_executables())
    assert listed == expected, f"ros2 pkg executables: {sorted(listed)}, setup.py: {sorted(expected)}"
    prefix = ros2(env, "pkg", "prefix", PACKAGE)
    assert prefix.stdout.strip() == str(colcon_ws.install / PACKAGE), prefix.stdout + prefix.stderr

    # the share dir holds what the launch files and nodes need
    for rel in ("package.xml", "launch/demo.launch.py", "launch/recognizer.launch.py",
                "launch/replay_recognizer.launch.py", "launch/two_robots.launch.py",
                "config/navigator.yaml", "config/recognizer.yaml", "config/record.yaml",
                "worlds/test_map.yaml", "worlds/test_map_dynamic.yaml", "rviz/gr_drl_ros.rviz"):
        assert (colcon_ws.share / rel).is_file(), f"{rel} not installed to {colcon_ws.share}"

    # Python code and data come from the colcon install, not from the checkout or the venv's
    # editable install; every entry point loads from there (run outside the repository).
    probe = r"""
import importlib, importlib.metadata as md, json, sys
from gr_drl_ros import paths
dist = md.distribution("gr_drl_ros")
eps = {ep.name: ep for ep in dist.entry_points if ep.group == "console_scripts"}
loaded, failed = [], {}
for name, ep in sorted(eps.items()):
    try:
        ep.load(); loaded.append(name)
    except Exception as e:  # report every one that does not load, not just the first
        failed[name] = f"{type(e).__name__}: {e}"
rel = ["config/navigator.yaml", "config/recognizer.yaml", "config/record.yaml",
       "worlds/test_map.yaml", "launch/demo.launch.py", paths.DEFAULT_MODEL]
print(json.dumps({"paths_file": paths.__file__, "dist": str(dist.locate_file("")),
                  "found": {r: str(paths.find_resource(r)) for r in rel},
                  "model": paths.default_model(), "loaded": loaded, "failed": failed}))
"""
    res = subprocess.run([sys.executable, "-c", probe], env=env, cwd=tmp_path,
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stdout + res.stderr
    info = json.loads(res.stdout.strip().splitlines()[-1])
    install = str(colcon_ws.install / PACKAGE)
    assert info["paths_file"].startswith(install), info
    assert info["dist"].startswith(install), info
    assert not info["failed"], f"entry points that do not load from the colcon install: {info['failed']}"
    assert set(info["loaded"]) == expected, info["loaded"]
    for rel, found in info["found"].items():
        assert found == str(colcon_ws.share / rel), f"{rel}: found {found}, want it in {colcon_ws.share}"
    assert info["model"] == str(colcon_ws.share / "models" / "gr_drl_td3.pt"), info["model"]


def test_ros2_run_sim_node_topics_listed(ros, colcon_ws):
    """``ros2 run gr_drl_ros sim_node`` starts (from the colcon install) and its topics appear."""
    env = colcon_ws.env(ros.env)
    sim = start_ros2_run(ros, colcon_ws, "sim_node")
    want = {"/odom", "/scan", "/clock"}
    topics = topic_list(env, want, timeout=90.0)
    assert sim.alive(), sim.output()
    assert want <= topics, f"ros2 topic list: {sorted(topics)}\nsim_node output:\n{sim.output()}"
    # the running node is the colcon-installed executable, not the venv's bin/sim_node
    cmdlines = group_cmdlines(sim.proc.pid)
    installed = str(colcon_ws.install / PACKAGE / "lib" / PACKAGE / "sim_node")
    assert any(installed in c for c in cmdlines), cmdlines
    nodes = poll_ros2(env, ["node", "list", "--no-daemon", "--spin-time", "3"],
                      lambda r: "/sim_node" in r.stdout.split(), 60.0)
    assert "/sim_node" in nodes.stdout.split(), nodes.stdout + nodes.stderr
    rc = sim.stop()  # SIGINT to the process group: ros2 run does not forward signals
    out = sim.log_path.read_text(errors="replace")  # (output() needs the log still open)
    assert rc == 0, f"ros2 run sim_node exited {rc} on SIGINT:\n{out}"
    assert "Traceback" not in out, out
