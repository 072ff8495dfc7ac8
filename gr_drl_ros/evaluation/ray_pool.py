"""The sweep's jobs on a Ray cluster: ``evaluate sweep --ray auto|ADDRESS|local``.

Every stage of the sweep (rollouts, temperature tuning, conditions) is a list of small picklable
jobs and a module-level function, handed to a pool's ``imap`` / ``imap_unordered``. By default
the pool is a local ``multiprocessing`` one (:func:`gr_drl_ros.evaluation.sweep.worker_pool`);
:class:`RayPool` is the same slice of that interface on Ray, so the same jobs spread over the
machines of a cluster with no other change and give the same results (the sweep sums results in
job order, not in the order they finish).

``--ray`` takes:

- ``auto``: the cluster this machine belongs to (``ray start --head`` here, or ``--address`` of
  another head given to ``ray start`` on this machine);
- ``HOST:PORT``: that cluster's head (or ``ray://HOST:10001`` through Ray Client);
- ``local``: a private single-machine instance for this run, bound to the loopback interface,
  with ``--workers`` CPUs (every core by default), shut down at the end.

Files travel by path, not by value: jobs name the checkpoints, the world files and the cached
trajectory sets of ``--cache``. On a cluster of several machines the checkout (or the installed
package) and the cache directory must be at the same path on every node, e.g. on a shared file
system; a worker that lacks a file fails with its node's address in the error. Ray's usage
statistics are switched off for runs this module starts.
"""

from __future__ import annotations

import os
from typing import Callable, Iterable, Iterator

LOCAL = "local"

#: torch threads per Ray worker process (the processes fill the cores), set on its first job
_THREADS_SET = False


class RayClusterError(RuntimeError):
    """Ray is missing, or the cluster of ``--ray`` cannot be started or reached."""


def _run_job(fn: Callable, job):
    """One job on a Ray worker: one torch thread per worker process, then ``fn(job)``; returns
    (the node's id, the result). A missing file names the node it was missing on."""
    global _THREADS_SET
    import ray

    if not _THREADS_SET:
        from gr_drl_ros.evaluation.trajectories import init_worker

        init_worker()
        _THREADS_SET = True
    try:
        return ray.get_runtime_context().get_node_id(), fn(job)
    except FileNotFoundError as e:
        node = ray.util.get_node_ip_address()
        raise FileNotFoundError(f"on Ray node {node}: {e} (every node needs the checkout and the --cache "
                                "directory at the same path, e.g. on a shared file system)") from e


def check_address(address: str) -> str:
    """``address`` stripped, refused if empty.

    Raises:
        ValueError: an empty address.
    """
    address = (address or "").strip()
    if not address:
        raise ValueError("--ray needs an address: auto, HOST:PORT, ray://HOST:PORT or local")
    return address


def reachable(address: str, timeout: float = 5.0) -> None:
    """Refuse a ``HOST:PORT`` (or ``ray://HOST:PORT``) that no server answers within ``timeout``
    seconds: Ray itself retries such an address for minutes before it gives up.

    Raises:
        RayClusterError: nothing accepts a connection there, naming the address.
        ValueError: the port is not a number.
    """
    import socket

    host, sep, port = address.removeprefix("ray://").rpartition(":")
    if not sep or not host:
        return  # a form Ray resolves itself (auto, a bare host): let it answer
    try:
        port_number = int(port)
    except ValueError:
        raise ValueError(f"--ray {address}: port '{port}' is not a number") from None
    try:
        socket.create_connection((host, port_number), timeout=timeout).close()
    except OSError as e:
        raise RayClusterError(f"--ray {address}: no Ray head answers there ({e}); start one with "
                           "'ray start --head' or use --ray local") from None


LOOPBACK = ("127.0.0.1", "localhost", "::1", "[::1]")


def _keep_loopback(ray, address: str) -> None:
    """Connect to a loopback ``address`` on loopback. Ray replaces 127.0.0.1 in an address with
    the machine's own address before it connects (``services.resolve_ip_for_localhost``), and
    a cluster started on loopback (``ray start --head --node-ip-address 127.0.0.1``) does not
    answer there: the driver then waits for it without end. Ray keeps loopback addresses where
    it runs without clusters (``ray_constants.ENABLE_RAY_CLUSTER``, off on macOS and Windows),
    so for a loopback address that switch is turned off in this process: the driver takes
    127.0.0.1 for its own node, as the nodes of such a cluster do."""
    host = address.removeprefix("ray://").rpartition(":")[0]
    if host in LOOPBACK:
        from ray._private import ray_constants

        ray_constants.ENABLE_RAY_CLUSTER = False


class RayPool:
    """The part of :class:`multiprocessing.pool.Pool` the sweep uses, on Ray tasks.

    Args:
        address: ``local``, ``auto``, ``HOST:PORT`` or ``ray://HOST:PORT`` (see the module).
        workers: CPUs of a ``local`` instance (0: every core); a cluster has its own.

    Raises:
        RayClusterError: Ray is not installed, or the cluster cannot be reached (naming the address).
    """

    def __init__(self, address: str, workers: int = 0) -> None:
        address = check_address(address)
        os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
        try:
            import ray
        except ImportError:
            raise RayClusterError("--ray needs the 'ray' package (pip install 'ray==2.61.0', as in "
                               "requirements.txt); without --ray the sweep uses a local process pool") from None
        self._ray = ray
        if address != LOCAL:
            reachable(address)
            _keep_loopback(ray, address)
        kwargs = {"include_dashboard": False, "log_to_driver": False}
        try:
            if address == LOCAL:
                # loopback only: a private instance must not open ports on the machine's network
                ray.init(num_cpus=workers or os.cpu_count() or 1, _node_ip_address="127.0.0.1", **kwargs)
            else:
                ray.init(address=address, **kwargs)
        except (ConnectionError, RuntimeError, ValueError) as e:
            raise RayClusterError(f"--ray {address}: cannot start or reach a Ray cluster: {e}") from e
        self.address = address
        self._task = ray.remote(num_cpus=1)(_run_job)
        #: jobs finished per Ray node id, in the order the nodes first answered
        self.jobs_by_node: dict[str, int] = {}
        #: the cluster's nodes alive when the pool started (id -> address)
        self.nodes = {n["NodeID"]: n.get("NodeManagerAddress", "") for n in ray.nodes() if n.get("Alive")}

    def _submit(self, fn: Callable, jobs: Iterable) -> list:
        return [self._task.remote(fn, job) for job in jobs]

    def _get(self, ref):
        node, result = self._ray.get(ref)
        self.jobs_by_node[node] = self.jobs_by_node.get(node, 0) + 1
        return result

    def summary(self) -> str:
        """One line: how many jobs ran on how many of the cluster's nodes."""
        n, used = sum(self.jobs_by_node.values()), len(self.jobs_by_node)
        per = ", ".join(f"{node[:8]}: {k}" for node, k in self.jobs_by_node.items())
        return (f"ray: {n} job{'s' * (n != 1)} on {used} of the cluster's {len(self.nodes)} "
                f"node{'s' * (len(self.nodes) != 1)} ({per})")

    def imap(self, fn: Callable, jobs: Iterable, chunksize: int = 1) -> Iterator:
        """``fn(job)`` for every job, all submitted now, yielded in job order."""
        refs = self._submit(fn, jobs)
        return (self._get(ref) for ref in refs)

    def imap_unordered(self, fn: Callable, jobs: Iterable, chunksize: int = 1) -> Iterator:
        """``fn(job)`` for every job, all submitted now, yielded as they finish."""
        refs = self._submit(fn, jobs)

        def finished():
            pending = refs
            while pending:
                done, pending = self._ray.wait(pending, num_returns=1)
                yield self._get(done[0])

        return finished()

    def close(self) -> None:
        """Disconnect (a ``local`` instance stops with it)."""
        self._ray.shutdown()

    def join(self) -> None:
        """Nothing to wait for once :meth:`close` returned (tasks are awaited by ``ray.get``)."""
