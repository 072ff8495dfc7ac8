"""Process-level helpers for the executables (rclpy is imported only inside the functions that use it).

Ctrl-C in a terminal sends SIGINT to the whole process group: under ``ros2 launch`` a node gets
it from the terminal and again, a moment later, from launch. :func:`init` and
:func:`spin_until_shutdown` make the first SIGINT (or SIGTERM) a stop request and ignore the
repeats, so a node never dies of the second one half-way through its teardown (exit code -2,
a ``KeyboardInterrupt`` traceback).

The nodes that load torch (navigator, recogniser) can take many seconds to finish Python's
interpreter teardown on a loaded machine (torch's own finalisers), and during that teardown
neither SIGINT nor SIGTERM is handled any more: launch then escalates to SIGKILL and reports
the node as having died. Once a node has destroyed itself and shut rclpy down there is nothing
left to clean up, so the executables leave at once.
"""

from __future__ import annotations

import os
import signal
import sys

#: whether a stop was requested (a first SIGINT/SIGTERM, or the spin ended) and whether this
#: module's handlers are installed under rclpy's
_STOP = {"requested": False, "installed": False}


def _on_stop_signal(signum, _frame) -> None:
    if _STOP["requested"]:
        return  # a repeat (launch forwards the terminal's Ctrl-C): the stop is under way
    _STOP["requested"] = True
    raise KeyboardInterrupt


def _install_stop_handlers() -> None:
    """Put :func:`_on_stop_signal` under rclpy's signal handlers (which call the Python handler
    that was in place when they were installed, after waking the executor)."""
    from rclpy.signals import (SignalHandlerOptions, get_current_signal_handlers_options,
                               install_signal_handlers, uninstall_signal_handlers)

    if _STOP["installed"]:
        return
    opts = get_current_signal_handlers_options()
    if opts == SignalHandlerOptions.NO:
        return  # the executable handles signals itself (stop_flag_on_signals)
    uninstall_signal_handlers()
    if opts in (SignalHandlerOptions.ALL, SignalHandlerOptions.SIGINT):
        signal.signal(signal.SIGINT, _on_stop_signal)
    if opts in (SignalHandlerOptions.ALL, SignalHandlerOptions.SIGTERM):
        signal.signal(signal.SIGTERM, _on_stop_signal)
    install_signal_handlers(opts)
    _STOP["installed"] = True


def init(args=None) -> None:
    """``rclpy.init(args=args)`` with the stop handlers in place from the start, so a Ctrl-C while
    the node is still being built (loading torch) is one ``KeyboardInterrupt`` too."""
    import rclpy

    rclpy.init(args=args)
    _install_stop_handlers()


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
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def spin_until_shutdown(node, teardown_s: float = 5.0) -> None:
    """Spin ``node`` until Ctrl-C, SIGTERM or an external shutdown, then destroy it and shut rclpy down.

    The one shutdown path of the nodes (house style: try/spin/except/finally). A SIGINT that lands
    while Python runs a finaliser loses its KeyboardInterrupt; the executor then finds the context
    shut down and raises RCLError (a RuntimeError): that is a normal stop too. Anything else
    propagates after the clean-up. From the first stop signal on, repeated SIGINTs and SIGTERMs
    are ignored (see the module docstring).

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
        _install_stop_handlers()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RuntimeError:
        if rclpy.ok():
            raise
    finally:
        _STOP["requested"] = True
        _bounded_teardown(node, teardown_s)
        ignore_stop_signals()


def ignore_stop_signals() -> None:
    """Ignore SIGINT and SIGTERM from now on: the node has stopped and only the interpreter's
    exit is left, during which Python resets its own handlers to the default (a repeated
    Ctrl-C would then kill the process: exit code -2). Ignored signals it leaves ignored."""
    _STOP["requested"] = True
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, signal.SIG_IGN)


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

    Repeats only set the flag again; from the interpreter's exit on they are ignored (Python
    would otherwise reset the handlers to the default first, and a late repeat kill the process).
    """
    import atexit

    flag = {"sig": None}

    def on_signal(signum, _frame):
        flag["sig"] = signum

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    atexit.register(ignore_stop_signals)
    return flag


def run_node(make, refused: tuple, report=None, args=None, leave_fast: bool = False, cleanup=None) -> int:
    """The ``main()`` of every spinning node: init, build, spin until a stop, tear down.

    Args:
        make: builds the node (after :func:`init`); a refused input raises one of ``refused``.
        refused: the exceptions that mean a bad model, world or parameter: reported in one line
            by ``report`` (default: ``PROG: error: MESSAGE`` on stderr), exit code 2. rclpy's
            own refusals of a ``-p NAME:=VALUE`` (a wrong type, a value out of a declared range)
            are refused the same way.
        report: how a refusal is told, ``report(exception)``.
        args: command-line arguments (None: ``sys.argv``, the program itself).
        leave_fast: when run as a program, skip the interpreter's teardown after a clean stop
            (the nodes that load torch: see the module docstring).
        cleanup: called with the node after the spin (releases what the node holds).

    Returns:
        0 after a stop (also a Ctrl-C while the node was being built), 2 on a refusal.
    """
    import rclpy
    from rclpy.exceptions import ParameterException
    from rclpy.executors import ExternalShutdownException

    init(args)
    try:
        node = make()
    except (*refused, ParameterException) as e:
        if report is not None:
            report(e)
        else:
            prog = os.path.basename(sys.argv[0]) or "node"
            print(f"{prog}: error: {e}", file=sys.stderr, flush=True)
        rclpy.try_shutdown()
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):  # a stop while the node was being built
        rclpy.try_shutdown()
        if leave_fast and args is None:
            exit_now(0)
        return 0
    except Exception:
        if rclpy.ok():
            raise
        return 0  # a stop during start-up shut the context down under the constructor
    try:
        spin_until_shutdown(node)
    finally:
        if cleanup is not None:
            cleanup(node)
    if leave_fast and args is None:
        exit_now(0)
    return 0


def run_flagged_node(prog: str, ros_args: list, stop: dict, make, body, refused: tuple = (), cleanup=None) -> int:
    """The ``main()`` of the nodes that run a job of their own until a stop flag (``record_bag``,
    ``replay_bag``): init with rclpy's signal handlers off (the flag of
    :func:`stop_flag_on_signals` takes SIGINT and SIGTERM), build, run ``body``, tear down.

    Args:
        prog: the program's name, for refusals (``PROG: MESSAGE``, exit code 2).
        ros_args: the ``--ros-args ...`` part of the command line.
        stop: the flag of :func:`stop_flag_on_signals`; set before the node exists: exit 0.
        make: builds the node; a refused input raises one of ``refused``.
        body: ``body(node, executor)``, the job: it returns when the flag is set or the job is done.
        cleanup: ``cleanup(node)`` before the node is destroyed (closes what it holds).

    Returns:
        0 after the job or a stop, 2 on a malformed ``--ros-args`` or a refusal.
    """
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    from gr_drl_ros.nodes.params import exit_code_for

    try:
        rclpy.init(args=[prog, *ros_args], signal_handler_options=SignalHandlerOptions.NO)
    except Exception as e:  # malformed --ros-args (rclpy raises its RCLError)
        return exit_code_for(prog, f"bad --ros-args: {str(e).split(', at ')[0]}")
    node = None
    try:
        if stop["sig"] is not None:
            return 0
        node = make()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        body(node, executor)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except refused as e:
        return exit_code_for(prog, e)
    finally:
        if node is not None:
            if cleanup is not None:
                cleanup(node)
            node.destroy_node()
        rclpy.try_shutdown()
    return 0
