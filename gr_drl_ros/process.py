"""Process-level helpers for the executables. No rclpy.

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
