"""``benchmark``: speed figures of the package, one subcommand per part.

    benchmark sim [--json]          simulator control steps/s, 180-beam laser, static/dynamic
    benchmark train [--json]        TD3 training throughput (env steps/s, updates/s)
    benchmark recognizer [--json]   recogniser update latency p50/p99, 5 and 100 goals
    benchmark e2e [--json]          cmd_vel published -> goal_estimate received, over DDS
    benchmark e2e --load-curve      the same at 50..1000 Hz: delivered fraction, latency, node CPU and RSS
    benchmark offline [--json]      offline recognition throughput over a bag (observations/s)
    benchmark all [--json]          all of the above in turn
    benchmark sb3 [--steps 50000]   our TD3 trainer beside Stable-Baselines3's, success side by side
                                    (trains both: tens of minutes; not part of 'all')

Machines are shared and noisy: compare figures measured in one run.
"""

from __future__ import annotations

import importlib
import sys
from typing import Optional

SUBCOMMANDS = {
    "sim": "gr_drl_ros.benchmarks.sim",
    "train": "gr_drl_ros.benchmarks.train",
    "recognizer": "gr_drl_ros.benchmarks.recognizer",
    "e2e": "gr_drl_ros.benchmarks.e2e",
    "offline": "gr_drl_ros.benchmarks.offline",
}
#: subcommands that train, run only when named
LONG = {"sb3": "gr_drl_ros.benchmarks.sb3"}


def main(argv: Optional[list[str]] = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help"):
        print(__doc__)
        return 0 if argv else 2
    sub, rest = argv[0], argv[1:]
    names = list(SUBCOMMANDS) if sub == "all" else [sub]
    rc = 0
    for name in names:
        module = SUBCOMMANDS.get(name) or LONG.get(name)
        if module is None:
            print(f"benchmark: unknown subcommand '{name}' (choose from {', '.join([*SUBCOMMANDS, *LONG])}, all)",
                  file=sys.stderr)
            return 2
        try:
            mod = importlib.import_module(module)
        except ImportError as e:
            print(f"benchmark {name}: not available ({e})", file=sys.stderr)
            rc = rc or 1
            continue
        rc = mod.main(rest) or rc
    return rc


if __name__ == "__main__":
    sys.exit(main())
