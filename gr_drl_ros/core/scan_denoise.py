"""Laser denoising in front of the recogniser's state builder. Pure numpy, no rclpy.

Why: the state min-pools the beams into sectors (:func:`gr_drl_ros.core.state.laser_sectors`), and
the minimum of noisy beams is biased low: with independent per-beam noise of standard deviation
sigma the minimum of 9 beams sits about 1.5 sigma below the true one, so a heavily corrupted
scan (10 dB SNR on a laser is sigma of a metre or more) shows phantom obstacles in every sector
and the rebuilt states are nothing the actor or critic saw in training. A median across
neighbouring beams before pooling removes most of that (docs/results.md measures it).

What, per scan (stateless, so the online recogniser and the offline evaluator agree exactly):

1. the noise level is estimated from the second differences of neighbouring beams,
   d_i = r_{i-1} - 2 r_i + r_{i+1}: on the piecewise-linear ranges of walls and obstacles they
   are ~0 except at the few edges, and under independent noise of standard deviation sigma they
   have standard deviation sqrt(6) sigma, so sigma_hat = median|d| / (0.6745 sqrt 6) (robust to
   the edges). Only triples of finite beams count; fewer than :data:`MIN_TRIPLES` give 0.
2. ``mode``: ``none`` leaves every scan as it is; ``median`` replaces each beam by the median of
   the ``window`` beams around it (edges padded with the end beams; a beam with no return,
   inf or NaN, counts as +inf, so a window mostly without returns stays without a return);
   ``auto`` (the recogniser's default) does that only for scans whose sigma_hat exceeds
   ``threshold`` metres (decided by counting, :func:`exceeds`, which costs no sort: about
   0.5 us a scan) and passes the others through unchanged, bit for bit: a clean simulated
   scan estimates about 1 mm, so the default 0.05 m leaves clean data exactly as it was.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

MODES = ("auto", "median", "none")
#: triples of finite neighbouring beams needed for a noise estimate
MIN_TRIPLES = 8
#: median|x| / 0.6745 estimates the standard deviation of a normal sample; d has variance 6 sigma^2
_MAD_TO_SIGMA = 1.0 / (0.6744897501960817 * math.sqrt(6.0))


@dataclass(frozen=True)
class ScanDenoise:
    """How scans are denoised before pooling (see the module docstring).

    Attributes:
        mode: ``auto`` (median only where the estimated noise exceeds ``threshold``),
            ``median`` (always) or ``none``.
        window: odd number of beams in the median, >= 3.
        threshold: metres of estimated per-beam noise above which ``auto`` filters, >= 0.
    """

    mode: str = "auto"
    window: int = 9
    threshold: float = 0.05

    def __post_init__(self):
        if self.mode not in MODES:
            raise ValueError(f"scan_denoise '{self.mode}' is not one of {', '.join(MODES)}")
        w = self.window
        if isinstance(w, bool) or not isinstance(w, (int, np.integer)) or w < 3 or w % 2 == 0:
            raise ValueError(f"scan_median_window={w!r} must be an odd integer >= 3")
        object.__setattr__(self, "window", int(w))
        if not (isinstance(self.threshold, (int, float)) and math.isfinite(self.threshold) and self.threshold >= 0):
            raise ValueError(f"scan_noise_threshold={self.threshold!r} must be a finite number >= 0 (metres)")

    def apply(self, ranges: np.ndarray) -> np.ndarray:
        """Denoised ranges, same shape (..., beams), float64. ``none`` and unfiltered ``auto``
        rows are the input values unchanged."""
        return self.apply_with_mask(ranges)[0]

    def apply_with_mask(self, ranges: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`apply`, and which scans (...,) were median-filtered."""
        r = np.asarray(ranges, dtype=np.float64)
        lead = r.shape[:-1]
        if self.mode == "none" or r.shape[-1] < 3:
            return r, np.zeros(lead, bool)
        if self.mode == "median":
            return median_beams(r, self.window), np.ones(lead, bool)
        flat = r.reshape(-1, r.shape[-1])
        noisy = exceeds(flat, self.threshold)
        if not noisy.any():
            return r, noisy.reshape(lead)
        out = flat.copy()
        out[noisy] = median_beams(flat[noisy], self.window)
        return out.reshape(r.shape), noisy.reshape(lead)


def estimate_noise(ranges: np.ndarray) -> np.ndarray:
    """Robust per-scan estimate of the per-beam noise standard deviation, metres.

    Args:
        ranges: (..., beams); non-finite beams (no return) are left out.
    Returns:
        (...,) estimates; 0 where fewer than :data:`MIN_TRIPLES` finite triples exist.
    """
    r = np.asarray(ranges, dtype=np.float64)
    if r.shape[-1] < 3:
        return np.zeros(r.shape[:-1])
    d, fin = _abs_second_differences(r)
    n = np.count_nonzero(fin, axis=-1)
    d = np.where(fin, d, np.inf)  # a triple with a non-finite beam: sorted last
    d.sort(axis=-1)
    k = np.maximum(n - 1, 0) // 2
    med = np.take_along_axis(d, k[..., None], -1)[..., 0]
    if np.any(n % 2 == 0):  # even count: mean of the two middle values
        k2 = np.minimum(n // 2, d.shape[-1] - 1)
        med2 = np.take_along_axis(d, k2[..., None], -1)[..., 0]
        med = np.where(n % 2 == 0, 0.5 * (med + med2), med)
    return np.where(n >= MIN_TRIPLES, med * _MAD_TO_SIGMA, 0.0)


def _abs_second_differences(r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """|r_{i-1} - 2 r_i + r_{i+1}| over the beams, and where it is finite (every beam of the
    triple returned)."""
    with np.errstate(invalid="ignore"):
        d = np.abs(r[..., :-2] - 2.0 * r[..., 1:-1] + r[..., 2:])
    return d, d < np.inf  # NaN and inf are False


def exceeds(ranges: np.ndarray, threshold: float) -> np.ndarray:
    """Whether each scan's noise estimate exceeds ``threshold`` metres, without sorting: the
    median of the n finite |d| exceeds c = threshold 0.6745 sqrt 6 exactly when more than n / 2
    of them do (for odd n; for even n this is the upper of the two middle values). Scans with
    fewer than :data:`MIN_TRIPLES` finite triples never exceed.

    Args:
        ranges: (..., beams).
    Returns:
        (...,) bool.
    """
    r = np.asarray(ranges, dtype=np.float64)
    if r.shape[-1] < 3:
        return np.zeros(r.shape[:-1], bool)
    d, fin = _abs_second_differences(r)
    n = np.count_nonzero(fin, axis=-1)
    above = np.count_nonzero((d > threshold / _MAD_TO_SIGMA) & fin, axis=-1)
    return (n >= MIN_TRIPLES) & (2 * above > n)


#: a median-of-9 selection network (19 compare-exchanges, after Paeth): after these, element
#: 4 holds the median of the 9 inputs
_MEDIAN9 = ((1, 2), (4, 5), (7, 8), (0, 1), (3, 4), (6, 7), (1, 2), (4, 5), (7, 8), (0, 3), (5, 8),
            (4, 7), (3, 6), (1, 4), (2, 5), (4, 7), (4, 2), (6, 4), (4, 2))


def median_beams(ranges: np.ndarray, window: int) -> np.ndarray:
    """Median over ``window`` neighbouring beams (odd), ends padded with the end beams;
    non-finite beams count as +inf. The default window of 9 runs as a selection network on
    whole arrays (faster than partitioning every window: 1.7x on the development machine);
    other windows partition."""
    r = np.asarray(ranges, dtype=np.float64)
    r = np.where(np.isnan(r), np.inf, r)
    h = window // 2
    pad = [(0, 0)] * (r.ndim - 1) + [(h, h)]
    padded = np.pad(r, pad, mode="edge")
    n = r.shape[-1]
    if window == 9:
        v = [padded[..., i:i + n].copy() for i in range(9)]  # v[i][..., j] = beam j - 4 + i
        tmp = np.empty_like(v[0])
        for a, b in _MEDIAN9:  # in place, no allocation: v[a] <- min, v[b] <- max
            np.minimum(v[a], v[b], out=tmp)
            np.maximum(v[a], v[b], out=v[b])
            v[a], tmp = tmp, v[a]
        return v[4]
    win = sliding_window_view(padded, window, axis=-1)
    return np.partition(win, h, axis=-1)[..., h]
