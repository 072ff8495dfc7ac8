"""Process-level helpers for the executables (rclpy is imported only inside :func:`spin_until_shutdown`).

The nodes that load torch (navigator, recogniser) can take many seconds to finish Python's
interpreter teardown on a loaded machine (torch's own finalisers), and during that teardown
neither SIGINT nor SIGTERM is handled any more: launch then escalates to SIGKILL and reports
the node as having died. Once a node has destroyed itself and shut rclpy down there is nothing
left to clean up, so the executables leave at once.
"""

from __future__ import annotations

import os
import sys


def exit_now(code: int) -> None:
    """Flush stdout/stderr and end the process with ``code``, skipping interpreter teardown."""
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # closed or broken pipe: nothing more can be written anyway
            pass
    os._exit(code)


def default_signal_handling() -> None:
    """``preexec_fn`` for child processes that are stopped with SIGINT.

    A command started in the background by a non-interactive shell (``cmd &``, a CI runner)
    inherits SIGINT as *ignored*, and Python then installs no KeyboardInterrupt handler, so the
    child would never see a Ctrl-C. Children of the demo and the tests get the default
    dispositions back.
    """
    import signal

    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def spin_until_shutdown(node, teardown_s: float = 5.0) -> None:
    """Spin ``node`` until Ctrl-C, SIGTERM or an external shutdown, then destroy it and shut rclpy down.

    The one shutdown path of the nodes (house style: try/spin/except/finally). A SIGINT that lands
    while Python runs a finaliser loses its KeyboardInterrupt; the executor then finds the context
    shut down and raises RCLError (a RuntimeError): that is a normal stop too. Anything else
    propagates after the clean-up.

    The clean-up is bounded: on a loaded machine a node has been seen not to end for over a
    minute after SIGINT and SIGTERM (CI: a recogniser, until launch killed it; where it blocked
    was not recorded), and destroying its DDS entities is all the work left after the spin. It
    runs in a thread; if it has not finished after ``teardown_s`` the process
    says so on stderr and leaves with exit code 0 (it stopped as asked; nothing is left to
    save). Should the block hold the interpreter itself, ``faulthandler`` ends the process a few
    seconds later with every thread's traceback on stderr (exit code 1).
    """
    import rclpy
    from rclpy.executors import ExternalShutdownException

    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RuntimeError:
        if rclpy.ok():
            raise
    finally:
        _bounded_teardown(node, teardown_s)


def _bounded_teardown(node, limit_s: float) -> None:
    import faulthandler
    import threading

    import rclpy

    name = node.get_name()
    failed: list = []

    def work():
        try:
            node.destroy_node()
            rclpy.try_shutdown()
        except BaseException as e:  # re-raised in the caller's thread
            failed.append(e)

    faulthandler.dump_traceback_later(limit_s + 5.0, exit=True)
    try:
        th = threading.Thread(target=work, name="teardown", daemon=True)
        th.start()
        th.join(limit_s)
        if th.is_alive():
            print(f"{name}: shutting down the node's DDS entities took over {limit_s:g} s; leaving without "
                  "waiting for it", file=sys.stderr, flush=True)
            exit_now(0)
    finally:
        faulthandler.cancel_dump_traceback_later()
    if failed:
        raise failed[0]


def stop_flag_on_signals() -> dict:
    """Catch SIGINT and SIGTERM into a flag instead of raising: ``flag["sig"]`` becomes the signal.

    For executables that must finish work after a stop request (the recorder drains what DDS has
    delivered and closes the bag; the player lets latched data reach late readers); they init
    rclpy with ``SignalHandlerOptions.NO`` and poll the flag.
    """
    import signal

    flag = {"sig": None}

    def on_signal(signum, _frame):
        flag["sig"] = signum

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    return flag
