"""Reserving a ROS_DOMAIN_ID on this machine, so that concurrent demos, benchmarks and test runs
never share a DDS domain. A reservation is a lock file in the temp dir named by the id
(created with O_EXCL); a lock older than an hour is taken as left by a crashed run. Free ids are
handed out least recently used first: a DDS participant can outlive the run that reserved its
domain for a while (an rclpy node still referenced after its context is shut down keeps serving
latched topics), so an id just given back is the last one to be reused. No rclpy.
"""

from __future__ import annotations

import os
import random
import tempfile
import time
from pathlib import Path

DOMAIN_LOCK_DIR = Path(tempfile.gettempdir()) / "gr_drl_ros_domain_ids"


def _last_used(used_dir: Path, i: int) -> float:
    try:
        return (used_dir / str(i)).stat().st_mtime
    except FileNotFoundError:
        return 0.0


def allocate_domain_id(lo: int = 1, hi: int = 200) -> tuple[int, Path]:
    """Reserve a free ROS_DOMAIN_ID in ``lo..hi``: the least recently reserved first, ties in
    random order.

    Returns:
        (id, lock file): unlink the lock file when done.
    Raises:
        RuntimeError: every id in the range is reserved.
    """
    used_dir = DOMAIN_LOCK_DIR / "last_used"
    used_dir.mkdir(parents=True, exist_ok=True)
    ids = list(range(lo, hi + 1))
    random.SystemRandom().shuffle(ids)
    ids.sort(key=lambda i: _last_used(used_dir, i))  # stable: the shuffle breaks ties
    now = time.time()
    for i in ids:
        lock = DOMAIN_LOCK_DIR / str(i)
        try:
            if lock.exists() and now - lock.stat().st_mtime > 3600:
                lock.unlink(missing_ok=True)
            fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
            os.write(fd, str(os.getpid()).encode())
            os.close(fd)
            (used_dir / str(i)).touch()
            return i, lock
        except FileExistsError:
            continue
    raise RuntimeError(f"no free ROS_DOMAIN_ID in {lo}..{hi} (locks in {DOMAIN_LOCK_DIR})")
