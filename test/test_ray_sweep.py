"""``evaluate sweep --ray``: the sweep's jobs on a local Ray instance give the same trajectories,
temperatures and results as the local process pool, stage by stage (rollouts, tuning,
conditions all go through Ray here: nothing is cached beforehand)."""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EVALUATE = str(ROOT / ".venv" / "bin" / "evaluate")


def _sweep(tmp_path: Path, name: str, *extra: str) -> tuple[dict, list]:
    out, cache = tmp_path / name, tmp_path / f"cache_{name}"
    args = [EVALUATE, "sweep", "--trials", "3", "--tune-trials", "2", "--world", "test_map",
            "--conditions", "sampling-100,gaussian-10db-50", "--recognizers", "default,boltzmann,cost,heading",
            "--max-steps", "80", "--out", str(out), "--cache", str(cache), "--no-plots", "--quiet", *extra]
    env = dict(os.environ, RAY_USAGE_STATS_ENABLED="0")
    r = subprocess.run(args, capture_output=True, text=True, timeout=600, env=env, cwd=ROOT)
    assert r.returncode == 0, r.stderr[-3000:]
    cached = sorted(cache.glob("*.npz"))
    return json.loads((out / "sweep.json").read_text()), [(p.name, p.read_bytes()) for p in cached]


def test_a_local_ray_instance_gives_the_process_pools_results(tmp_path):
    if os.environ.get("CI") != "true":  # CI's venv has Ray (requirements.txt): there it must run
        pytest.importorskip("ray", reason="--ray needs the 'ray' package (requirements.txt installs it)")
    pooled, pooled_files = _sweep(tmp_path, "pool", "--workers", "2")
    rayed, ray_files = _sweep(tmp_path, "ray", "--workers", "2", "--ray", "local")
    assert rayed["command"].endswith("--ray local")
    assert [n for n, _ in ray_files] == [n for n, _ in pooled_files] and len(ray_files) == 2
    assert ray_files == pooled_files  # the same rollouts, byte for byte
    assert rayed["temperature_tuning"]["result"] == pooled["temperature_tuning"]["result"]
    assert rayed["results"] == pooled["results"]
    assert set(rayed["results"]["test_map"]["gaussian-10db-50"]) == {"default", "boltzmann", "cost", "heading"}


def test_two_ray_nodes_share_the_jobs_and_give_the_same_results(tmp_path):
    """A cluster of two Ray nodes (two raylets of one CPU each, both on this machine's loopback:
    the nearest to several machines a test can get here), reached by its address as a remote
    cluster would be: the jobs spread over both nodes, and the results are the pool's."""
    if os.environ.get("CI") != "true":
        pytest.importorskip("ray", reason="--ray needs the 'ray' package (requirements.txt installs it)")
    from ray.cluster_utils import Cluster

    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    node = {"num_cpus": 1, "node_ip_address": "127.0.0.1", "include_dashboard": False}
    cluster = Cluster(initialize_head=True, head_node_args=node, enable_token_auth=False)
    try:
        cluster.add_node(**node)
        cluster.wait_for_nodes()
        rayed, ray_files = _sweep(tmp_path, "cluster", "--ray", cluster.address)
    finally:
        cluster.shutdown()
    pooled, pooled_files = _sweep(tmp_path, "pool", "--workers", "2")
    assert rayed["ray"]["nodes"] == 2, rayed["ray"]
    jobs = rayed["ray"]["jobs_by_node"]
    assert len(jobs) == 2 and all(n > 0 for n in jobs.values()), jobs  # both nodes ran jobs
    assert ray_files == pooled_files and len(ray_files) == 2
    assert rayed["temperature_tuning"]["result"] == pooled["temperature_tuning"]["result"]
    assert rayed["results"] == pooled["results"]


def test_addresses_are_checked_before_ray_is_asked():
    from gr_drl_ros.evaluation.ray_pool import RayClusterError, check_address, reachable

    with pytest.raises(ValueError, match="--ray needs an address"):
        check_address("  ")
    assert check_address(" auto ") == "auto"
    with pytest.raises(RayClusterError, match="no Ray head answers there"):
        reachable("127.0.0.1:1", timeout=2)
    with pytest.raises(ValueError, match="port 'x' is not a number"):
        reachable("ray://127.0.0.1:x")
    reachable("auto")  # left to Ray, which looks for the cluster this machine joined
