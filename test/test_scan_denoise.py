"""The laser denoiser in front of the recogniser (gr_drl_ros.core.scan_denoise): the noise estimate,
the median, the ``auto`` switch and its wiring into the recogniser. Pure tests: no rclpy."""

from __future__ import annotations

import numpy as np
import pytest

from gr_drl_ros.core.filters import FilterConfig, filter_arrays
from gr_drl_ros.core.recognizer import Observation, Recognizer, RecognizerConfig, score_batch
from gr_drl_ros.core.scan_denoise import ScanDenoise, estimate_noise, exceeds, median_beams
from gr_drl_ros.core.state import StateSpec, laser_sectors
from gr_drl_ros.core.td3 import TD3, TD3Config, load_policy
from sim_bridge.world import World
from sim_bridge.world_config import load_world


def room_scan() -> np.ndarray:
    """A hand-made 180-beam scan: a slanted wall, a box edge, an obstacle and no-return gaps."""
    r = np.linspace(2.0, 5.0, 180)  # a wall seen at a grazing angle: linear in the beam index
    r[40:52] = 1.2  # an obstacle 12 beams wide
    r[120:150] = np.inf  # open space: no return
    r[90:] += 0.8  # a step (a box edge)
    return r


@pytest.fixture(scope="module")
def sim_scans():
    """Clean scans of the real simulator on the test map, along a short drive."""
    world = World(load_world("test_map_dynamic"), seed=4)
    world.reset()
    out = []
    for _ in range(30):
        world.step(0.4, 0.3)
        out.append(world.scan())
    world.close()
    return np.array(out)


def test_noise_estimate_is_near_zero_on_clean_scans_and_tracks_added_noise(sim_scans):
    assert estimate_noise(room_scan()) < 1e-3
    assert np.all(estimate_noise(sim_scans) < 0.01)  # far below the default threshold 0.05 m
    rng = np.random.default_rng(0)
    for sigma in (0.1, 0.5, 1.5):
        noisy = sim_scans + rng.normal(0.0, sigma, sim_scans.shape)
        est = estimate_noise(noisy)
        assert est.shape == (len(sim_scans),)
        assert np.median(est) == pytest.approx(sigma, rel=0.15)


def test_noise_estimate_needs_enough_finite_beams():
    r = np.full(180, np.inf)
    r[:9] = np.random.default_rng(1).normal(3.0, 1.0, 9)  # 7 finite triples: no estimate
    assert estimate_noise(r) == 0.0
    r[9] = 3.0  # 8 triples
    assert estimate_noise(r) > 0.1


def test_median_keeps_wide_obstacles_and_gaps_and_removes_spikes():
    r = room_scan()
    spiky = r.copy()
    spiky[[10, 70, 100]] = 0.2  # single-beam dropouts to a phantom obstacle
    m = median_beams(spiky, 9)
    assert m.shape == r.shape
    np.testing.assert_allclose(m[[10, 70, 100]], r[[10, 70, 100]], atol=0.1)
    assert np.all(m[42:50] == 1.2)  # the obstacle survives (12 beams > window / 2)
    assert np.all(np.isinf(m[124:146]))  # a window mostly without returns stays without
    nan = r.copy()
    nan[125] = np.nan
    assert np.isinf(median_beams(nan, 5)[125])


def test_auto_passes_clean_scans_through_unchanged_and_filters_noisy_ones(sim_scans):
    d = ScanDenoise()
    assert d.mode == "auto"
    np.testing.assert_array_equal(d.apply(sim_scans), sim_scans)  # bit for bit
    mixed = sim_scans.copy()
    mixed[::2] += np.random.default_rng(2).normal(0.0, 0.5, mixed[::2].shape)
    out = d.apply(mixed)
    np.testing.assert_array_equal(out[1::2], sim_scans[1::2])
    np.testing.assert_array_equal(out[::2], median_beams(mixed[::2], 9))
    out2, mask = d.apply_with_mask(mixed)
    np.testing.assert_array_equal(out2, out)
    assert mask.tolist() == [k % 2 == 0 for k in range(len(mixed))]
    assert np.array_equal(ScanDenoise("median").apply(sim_scans), median_beams(sim_scans, 9))
    assert np.array_equal(ScanDenoise("none").apply(mixed), mixed)


def test_denoising_removes_most_of_the_phantom_obstacles_at_10_db(sim_scans):
    """The reason it exists: min-pooled sectors of a 10 dB scan are far too close; denoised
    they are much nearer the clean ones."""
    spec = StateSpec()
    T = len(sim_scans)
    _, noisy = filter_arrays(np.zeros((T, 3)), sim_scans, np.zeros((T, 2)), np.zeros((T, 2)),
                             FilterConfig(noise="gaussian", snr_db=10.0, seed=5, channels=("scan",)))
    clean = laser_sectors(sim_scans, spec)
    err_raw = np.abs(laser_sectors(noisy["ranges"], spec) - clean).mean()
    err_dn = np.abs(laser_sectors(ScanDenoise().apply(noisy["ranges"]), spec) - clean).mean()
    assert err_raw * spec.range_max > 0.5  # metres: the phantom obstacles
    assert err_dn < 0.5 * err_raw


@pytest.mark.parametrize("kw, field", [({"mode": "mean"}, "scan_denoise"), ({"window": 8}, "scan_median_window"),
                                       ({"window": 1}, "scan_median_window"), ({"window": 9.0}, "scan_median_window"),
                                       ({"threshold": -0.1}, "scan_noise_threshold"),
                                       ({"threshold": float("nan")}, "scan_noise_threshold")])
def test_bad_settings_are_refused_naming_the_field(kw, field):
    with pytest.raises(ValueError, match=field):
        ScanDenoise(**kw)
    cfg_kw = {{"mode": "scan_denoise", "window": "scan_median_window", "threshold": "scan_noise_threshold"}[k]: v
              for k, v in kw.items()}
    with pytest.raises(ValueError, match=field):
        RecognizerConfig(**cfg_kw)


@pytest.fixture(scope="module")
def policy(tmp_path_factory):
    path = tmp_path_factory.mktemp("model") / "random.pt"
    TD3(StateSpec(), TD3Config(hidden1=32, hidden2=32), seed=7).save(path)
    return load_policy(path)


def test_recogniser_online_and_offline_use_the_same_denoiser(policy):
    goals = np.array([[3.0, 3.0], [3.0, -3.0], [0.0, 4.0]])
    rng = np.random.default_rng(3)
    T = 12
    ranges = room_scan()[None].repeat(T, 0) + rng.normal(0.0, 0.4, (T, 180))
    poses = np.c_[np.linspace(-3, 0, T), np.zeros(T), np.zeros(T)]
    cmds = np.c_[np.full(T, 0.4), rng.uniform(-0.5, 0.5, T)]
    prev = np.r_[[[0.0, 0.0]], cmds[:-1]]
    per_mode = {}
    for mode in ("auto", "none"):
        cfg = RecognizerConfig(measure="likelihood", scan_denoise=mode)  # score_batch's default measure
        rec = Recognizer(policy, goals, cfg)
        online = np.array([rec.step_scores(Observation(0.1 * t, tuple(poses[t]), ranges[t], tuple(prev[t]),
                                                       tuple(cmds[t]))) for t in range(T)])
        offline = score_batch(policy, ranges, poses, prev, cmds, goals, denoise=cfg.denoise)
        np.testing.assert_allclose(online, offline, rtol=1e-5, atol=1e-6)
        assert rec.last_scan_filtered == (mode == "auto")
        per_mode[mode] = offline
    assert not np.allclose(per_mode["auto"], per_mode["none"])  # the noisy scans were filtered


def test_changing_the_denoiser_restarts_the_running_scores(policy):
    rec = Recognizer(policy, np.array([[3.0, 3.0], [3.0, -3.0]]))
    rec.update(Observation(0.0, (0.0, 0.0, 0.0), room_scan(), (0.0, 0.0), (0.3, 0.1)))
    rec.configure(RecognizerConfig(temperature=3.0))
    assert rec.n_updates == 1  # temperature only: scores kept
    rec.configure(RecognizerConfig(temperature=3.0, scan_median_window=5))
    assert rec.n_updates == 0


def test_the_auto_switch_agrees_with_the_noise_estimate(sim_scans):
    rng = np.random.default_rng(6)
    scans = np.concatenate([sim_scans + rng.normal(0.0, s, sim_scans.shape) for s in (0.0, 0.02, 0.04, 0.06, 0.1)])
    scans[::7, ::5] = np.inf  # uneven counts of finite triples too
    est = estimate_noise(scans)
    for thr in (0.03, 0.05, 0.08):
        got = exceeds(scans, thr)
        clear = np.abs(est - thr) > 1e-3  # away from the even-count tie
        np.testing.assert_array_equal(got[clear], est[clear] > thr)
        assert 0 < got.sum() < len(scans)


@pytest.mark.parametrize("window", [3, 5, 9, 11])
def test_median_equals_numpy_median_of_each_window(window):
    """The window-9 selection network and the partition path both give numpy's median of every
    (edge-padded) window, with no-returns as +inf, ties and NaN included."""
    from numpy.lib.stride_tricks import sliding_window_view

    rng = np.random.default_rng(window)
    r = np.round(rng.normal(3.0, 1.0, (64, 180)), 1)  # rounding makes ties
    r[rng.random(r.shape) < 0.25] = np.inf
    r[rng.random(r.shape) < 0.05] = np.nan
    h = window // 2
    padded = np.pad(np.where(np.isnan(r), np.inf, r), ((0, 0), (h, h)), mode="edge")
    ref = np.sort(sliding_window_view(padded, window, axis=-1), axis=-1)[..., h]
    got = median_beams(r, window)
    assert got.shape == r.shape
    np.testing.assert_array_equal(got, ref)
    np.testing.assert_array_equal(median_beams(r[0], window), ref[0])  # one scan (1-D) too
