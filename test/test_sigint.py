"""Ctrl-C as a terminal sends it: SIGINT to the whole process group, and a second one a moment
later (under ``ros2 launch`` a node gets the terminal's and then the one launch forwards).
Every executable that talks DDS must exit 0 within 2 s, with no traceback.

``ros2 run`` and ``ros2 launch`` under a group SIGINT are tested in test_colcon.py and
test_launch.py.
"""

from __future__ import annotations

import os
import signal
import time

import pytest

from ros_helpers import REPO

#: after the first SIGINT, the repeat (launch forwards the terminal's) comes this much later
REPEAT_S = 0.02
#: the exit must follow the first SIGINT within this many seconds
EXIT_S = 2.0
BAG = sorted(p.parent for p in (REPO / "bags").glob("*/metadata.yaml"))[0]


def _executables(tmp):
    return {
        "sim_node": (["--ros-args", "-p", "world:=test_map"], "world 'test_map'"),
        "navigator_node": (["--ros-args", "-p", "world:=test_map", "-p", "goal_name:=G2"], "goal G2"),
        "recognizer_node": ([], "measure "),
        "record_bag": (["--ros-args", "-p", f"output:={tmp / 'bag'}"], "recording "),
        "replay_bag": ([str(BAG), "--loop", "--rate", "0.5"], "playing "),
    }


def _group_sigint(proc, repeats: int) -> float:
    """SIGINT to the process group ``repeats`` times; seconds from the first to the exit."""
    t0 = time.monotonic()
    for k in range(repeats):
        if k:
            time.sleep(REPEAT_S)
        try:
            os.killpg(proc.proc.pid, signal.SIGINT)
        except ProcessLookupError:
            break
    try:
        proc.proc.wait(30.0)
    except Exception:
        pass
    return time.monotonic() - t0


@pytest.mark.parametrize("repeats", [1, 2], ids=["once", "twice"])
@pytest.mark.parametrize("exe", ["sim_node", "navigator_node", "recognizer_node", "record_bag", "replay_bag"])
def test_group_sigint_exits_0_without_traceback_within_2_s(ros, exe, repeats):
    args, ready = _executables(ros.tmp)[exe]
    proc = ros.start(exe, *args)
    assert proc.wait_for_output(ready, 120.0), f"{exe} never printed '{ready}':\n{proc.output()}"
    time.sleep(0.5)  # running, not starting
    took = _group_sigint(proc, repeats)
    rc = proc.stop()  # (already stopped: collects the code; SIGKILLs only a hung one)
    out = proc.log_path.read_text(errors="replace")
    assert rc == 0, f"{exe}: exit code {rc} after {repeats} group SIGINT(s)\n{out[-3000:]}"
    assert "Traceback" not in out and "KeyboardInterrupt" not in out, out[-3000:]
    assert took <= EXIT_S, f"{exe}: exited {took:.2f} s after the first SIGINT (limit {EXIT_S} s)\n{out[-2000:]}"
