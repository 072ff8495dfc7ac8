"""Observation filters: delivered fraction, outage structure, empirical SNR, seeding, and the
online filter equal to the offline arrays (pure core, no ROS)."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

from gr_drl_ros.core.filters import (FilterConfig, ObservationFilter, add_noise, delivery_mask,
                                filter_arrays, streams)
from gr_drl_ros.core.recognizer import Observation


def runs_of(mask: np.ndarray, value: bool) -> np.ndarray:
    """Lengths of the maximal runs of ``value`` in a bool mask."""
    m = np.concatenate([[0], (mask == value).astype(int), [0]])
    d = np.diff(m)
    return np.flatnonzero(d == -1) - np.flatnonzero(d == 1)


def trajectory(T: int = 4000, seed: int = 1):
    rng = np.random.default_rng(seed)
    poses = np.c_[np.cumsum(rng.normal(0, 0.01, (T, 2)), 0) + [1.0, 2.0], np.sin(np.arange(T) * 0.01)]
    ranges = rng.uniform(3.0, 7.0, (T, 180))
    ranges[:, ::7] = np.inf
    cmds = np.c_[rng.uniform(0, 0.5, T), rng.uniform(-1, 1, T)]
    prev = np.r_[[[0.0, 0.0]], cmds[:-1]]
    return poses, ranges, prev, cmds


@pytest.mark.parametrize("p", [0.05, 0.1, 0.3, 0.5, 0.77, 1.0])
def test_sampling_delivers_fraction_spread_uniformly(p):
    n = 1000
    m = delivery_mask(n, FilterConfig(observability=p, mode="sampling", seed=3))
    assert abs(int(m.sum()) - p * n) <= 1
    gaps = np.diff(np.flatnonzero(m))
    assert set(gaps.tolist()) <= {math.floor(1 / p), math.ceil(1 / p)}


@pytest.mark.parametrize("p, mean_outage", [(0.5, 10.0), (0.3, 10.0), (0.05, 19.0)])
def test_failure_fraction_and_contiguous_outages(p, mean_outage):
    n = 200_000
    cfg = FilterConfig(observability=p, mode="failure", outage_steps=10.0, seed=5)
    m = delivery_mask(n, cfg)
    assert abs(m.mean() - p) < 0.01
    outages = runs_of(m, False)
    assert abs(outages.mean() - mean_outage) / mean_outage < 0.05
    # sampling at the same rate misses at most ceil(1/p) - 1 steps in a row; failures come in
    # fewer (when p allows), geometric, much longer outages
    samp = runs_of(delivery_mask(n, FilterConfig(observability=p, mode="sampling")), False)
    assert samp.max() <= math.ceil(1 / p) - 1
    assert outages.max() > 2 * samp.max() and outages.std() > 0.5 * outages.mean()
    if p >= 0.3:
        assert len(outages) < len(samp) / 2


@pytest.mark.parametrize("p", [0.05, 0.1, 0.3, 0.5])
def test_failure_exact_mask_has_exact_fraction(p):
    cfg = FilterConfig(observability=p, mode="failure", outage_steps=10.0)
    rng = np.random.default_rng(0)
    for n in (40, 157, 300):
        m = delivery_mask(n, cfg, rng, exact=True)
        missing = int(round((1 - p) * n))
        assert int((~m).sum()) == missing
        k = len(runs_of(m, False))
        assert 1 <= k <= max(1, round(missing / 10.0))


def test_seeding_reproduces_and_seeds_differ():
    poses, ranges, prev, cmds = trajectory(500)
    a = filter_arrays(poses, ranges, prev, cmds, FilterConfig(0.3, "failure", "laplace", 20.0, seed=7))
    b = filter_arrays(poses, ranges, prev, cmds, FilterConfig(0.3, "failure", "laplace", 20.0, seed=7))
    c = filter_arrays(poses, ranges, prev, cmds, FilterConfig(0.3, "failure", "laplace", 20.0, seed=8))
    assert np.array_equal(a[0], b[0]) and all(np.array_equal(a[1][k], b[1][k]) for k in a[1])
    assert not np.array_equal(a[1]["poses"], c[1]["poses"])
    assert not np.array_equal(a[0], c[0])


@pytest.mark.parametrize("noise", ["none", "gaussian", "laplace", "poisson"])
@pytest.mark.parametrize("mode", ["sampling", "failure"])
def test_online_filter_equals_offline_arrays(noise, mode):
    poses, ranges, prev, cmds = trajectory(600)
    cfg = FilterConfig(observability=0.3, mode=mode, noise=noise, snr_db=15.0, seed=11, outage_steps=4)
    mask, out = filter_arrays(poses, ranges, prev, cmds, cfg)
    f = ObservationFilter(cfg)
    got = [f.apply(Observation(0.1 * t, tuple(poses[t]), ranges[t], tuple(prev[t]), tuple(cmds[t])))
           for t in range(len(poses))]
    assert np.array_equal(np.array([g is not None for g in got]), mask)
    assert f.delivered == int(mask.sum()) and f.offered == len(poses)
    d = [g for g in got if g is not None]
    np.testing.assert_allclose(np.array([g.pose for g in d]), out["poses"][mask], rtol=0, atol=1e-12)
    np.testing.assert_allclose(np.array([g.cmd for g in d]), out["cmds"][mask], rtol=0, atol=1e-12)
    np.testing.assert_allclose(np.array([g.prev_cmd for g in d]), out["prev_cmds"][mask], rtol=0, atol=1e-12)
    np.testing.assert_allclose(np.stack([g.ranges for g in d]), out["ranges"][mask], rtol=0, atol=1e-12)
    # a reset restarts the streams: the same sequence again
    f.reset()
    again = f.apply(Observation(0.0, tuple(poses[0]), ranges[0], tuple(prev[0]), tuple(cmds[0])))
    assert (again is None) == (got[0] is None)


def empirical_snr_db(clean: np.ndarray, noisy: np.ndarray) -> float:
    fin = np.isfinite(clean)
    return 10 * math.log10(np.mean(clean[fin] ** 2) / np.mean((noisy[fin] - clean[fin]) ** 2))


@pytest.mark.parametrize("noise", ["gaussian", "laplace", "poisson"])
@pytest.mark.parametrize("snr", [10.0, 50.0, 80.0])
@pytest.mark.parametrize("power", ["running", "episode"])
def test_empirical_snr_matches_request(noise, snr, power):
    rng = np.random.default_rng(2)
    T = 20000
    signals = {
        "v": rng.uniform(0.0, 0.5, T),
        "omega": rng.uniform(-1.0, 1.0, T),
        "x": 2.0 + 0.5 * np.sin(np.arange(T) * 0.01) + rng.normal(0, 0.01, T),
    }
    cfg = FilterConfig(noise=noise, snr_db=snr)
    for name, s in signals.items():
        y = add_noise(s[:, None], cfg, np.random.default_rng(4), power=power)[:, 0]
        assert abs(empirical_snr_db(s, y) - snr) < 0.25, (name, empirical_snr_db(s, y))


@pytest.mark.parametrize("noise", ["gaussian", "laplace", "poisson"])
def test_scan_noise_keeps_no_return_and_meets_snr(noise):
    poses, ranges, prev, cmds = trajectory(3000)
    cfg = FilterConfig(noise=noise, snr_db=25.0, channels=("scan",))
    _, out = filter_arrays(poses, ranges, prev, cmds, cfg)
    assert np.array_equal(np.isinf(out["ranges"]), np.isinf(ranges))
    assert np.all(out["ranges"][np.isfinite(out["ranges"])] >= 0)
    assert abs(empirical_snr_db(ranges, out["ranges"]) - 25.0) < 0.25
    # channels not listed are untouched
    assert np.array_equal(out["poses"], poses) and np.array_equal(out["cmds"], cmds)


def test_pose_noise_wraps_yaw_and_touches_only_listed_channels():
    poses, ranges, prev, cmds = trajectory(2000)
    poses[:, 2] = np.pi - 0.01
    _, out = filter_arrays(poses, ranges, prev, cmds, FilterConfig(noise="gaussian", snr_db=10.0,
                                                                   channels=("pose",)))
    assert np.all(out["poses"][:, 2] <= np.pi) and np.all(out["poses"][:, 2] > -np.pi)
    assert np.any(out["poses"][:, 2] < 0)  # some wrapped past +pi
    assert np.array_equal(out["ranges"], ranges) and np.array_equal(out["cmds"], cmds)
    assert abs(empirical_snr_db(poses[:, 0], out["poses"][:, 0]) - 10.0) < 0.5


def test_passthrough_and_streams_independent():
    poses, ranges, prev, cmds = trajectory(100)
    mask, out = filter_arrays(poses, ranges, prev, cmds, FilterConfig())
    assert mask.all() and np.array_equal(out["poses"], poses) and np.array_equal(out["ranges"], ranges)
    assert FilterConfig().passthrough and not FilterConfig(observability=0.5).passthrough
    s = streams(0)
    assert s["pose"].random() != s["scan"].random()


@pytest.mark.parametrize("kw, field", [
    ({"observability": 0.0}, "observability"), ({"observability": 1.5}, "observability"),
    ({"observability": float("nan")}, "observability"), ({"mode": "burst"}, "mode"),
    ({"noise": "pink"}, "noise"), ({"snr_db": float("inf")}, "snr_db"),
    ({"channels": ("pose", "imu")}, "imu"), ({"outage_steps": 0.5}, "outage_steps"), ({"seed": -1}, "seed"),
])
def test_bad_config_is_refused_with_the_field(kw, field):
    with pytest.raises(ValueError, match=field):
        FilterConfig(**kw)


def test_core_imports_without_rclpy():
    code = ("import sys; sys.modules['rclpy'] = None; "
            "import gr_drl_ros.core.filters, gr_drl_ros.core.recognizer; print('ok')")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and "ok" in r.stdout, r.stderr
