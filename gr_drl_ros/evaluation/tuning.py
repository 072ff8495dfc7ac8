"""Fitting a recogniser's temperature: the objective, the grids and the one selection rule.

The temperature of a Boltzmann posterior changes no argmax, only how far the posterior can be
trusted. Both ``evaluate sweep`` (on tuning trials of every world) and ``evaluate calibrate``
(on recorded bags of the robot it will watch) fit it the same way:

1. **Objective**: the online log loss, ``-log p(true goal)`` at the fractions
   :data:`gr_drl_ros.core.metrics.FRACTIONS` (10 %, 20 %, ..., 100 %) of each run, summed over
   runs by :func:`grid_losses` and averaged over every point.
2. **Grid**: a log-spaced grid per recogniser (:data:`T_GRID`, units of its running score).
3. **Choice** (:func:`fit_temperature`), with the rule given by the caller:

   - ``tolerance=None``: the temperature of the lowest loss (the smallest on ties). The sweep
     uses it: its tuning trials mix clean, sparse and noisy conditions, so the recogniser is
     wrong on some points and the loss has a minimum inside the grid.
   - ``tolerance=t``: the *largest* temperature whose loss is within ``t`` nats per point of the
     lowest. ``evaluate calibrate`` uses it (0.01 by default): on a few bags where the
     recogniser is right everywhere the loss only falls as the temperature does, and the lowest
     of the grid would make it certain of everything, mistakes included.

No rclpy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Optional, Sequence

import numpy as np

#: temperature grids (units of each measure's running score; metres for the cost baselines and
#: the reference ``nearest``, radians of heading error for the reference ``heading``, whose
#: errors lie in [0, pi]: 10 rad is already near uniform)
T_GRID = {"maxutil": np.logspace(-2, 6, 41), "advantage": np.logspace(-3, 6, 46),
          "likelihood": np.logspace(-2, 5, 36), "cost": np.logspace(-2, 2, 33),
          "cost_fmm": np.logspace(-2, 2, 33), "boltzmann": np.logspace(-1, 4, 31),
          "nearest": np.logspace(-2, 2, 33), "heading": np.logspace(-3, 1, 33)}
T_GRID["default"] = T_GRID["maxutil"]  # the sweep's "default" recogniser is maxutil (with forgetting)
#: the grid of a measure without its own (every measure the node takes can be calibrated)
WIDE_T_GRID = np.logspace(-3, 6, 46)


def temperature_grid(recognizer: str) -> np.ndarray:
    """The temperatures a recogniser's fit tries: its own grid, else :data:`WIDE_T_GRID`."""
    return T_GRID.get(recognizer, WIDE_T_GRID)
#: the sweep's tuning trials use seeds from here on (its trials use --seed .. --seed + trials - 1)
TUNE_SEED0 = 500_000
#: conditions whose tuning trials fit the sweep's temperatures, mixed like the standard sweep (2 of
#: 9 at 10 dB, as 6 of its 28 are): clean, sparse, outages, mild and heavy noise of each kind
#: tuning trials take filter seeds of their own: this offset plus the condition's place
TUNE_FILTER_OFFSET = 1000
TUNE_CONDITIONS = ("sampling-100", "sampling-30", "sampling-5", "failure-10", "failure-50",
                   "gaussian-50db-50", "laplace-80db-100", "gaussian-10db-100", "poisson-10db-50")
#: time slack so that a sample exactly at a fraction of the run counts as seen by then
_TIME_SLACK = 1e-9


def fraction_indices(times: np.ndarray, duration: float) -> np.ndarray:
    """For each fraction ``f`` of :data:`~gr_drl_ros.core.metrics.FRACTIONS`, the index of the last
    entry of the sorted ``times`` at or before ``f * duration``; -1 where there is none yet."""
    from gr_drl_ros.core.metrics import FRACTIONS

    return np.array([np.searchsorted(times, f * duration + _TIME_SLACK, "right") - 1 for f in FRACTIONS])


@dataclass(frozen=True)
class GridLoss:
    """The objective summed over the temperatures of a grid, for some points."""

    log_loss_sum: np.ndarray  #: (len(grid),) summed -log p(true goal)
    brier_sum: np.ndarray  #: (len(grid),) summed multi-class Brier score
    n: int  #: points summed

    def __add__(self, other: "GridLoss") -> "GridLoss":
        return GridLoss(self.log_loss_sum + other.log_loss_sum, self.brier_sum + other.brier_sum,
                        self.n + other.n)

    @classmethod
    def zeros(cls, size: int) -> "GridLoss":
        return cls(np.zeros(size), np.zeros(size), 0)

    def mean_log_loss(self) -> np.ndarray:
        """Log loss per point at each temperature (the sums themselves when there are no points)."""
        return self.log_loss_sum / max(self.n, 1)


def grid_losses(grid: Sequence[float], posterior_at: Callable[[float], np.ndarray], true_goal: int) -> GridLoss:
    """The objective of one run at every temperature of ``grid``.

    Args:
        grid: the temperatures.
        posterior_at: ``T -> (F, G)`` posteriors of the run at its fit points.
        true_goal: the run's true goal index.
    """
    from gr_drl_ros.core.metrics import brier_score, log_loss

    log_losses, briers = np.zeros(len(grid)), np.zeros(len(grid))
    n = 0
    for k, temperature in enumerate(grid):
        p = posterior_at(float(temperature))
        truth = [true_goal] * len(p)
        log_losses[k] = log_loss(p, truth) * len(truth)
        briers[k] = brier_score(p, truth) * len(truth)
        n = len(truth)
    return GridLoss(log_losses, briers, n)


@dataclass(frozen=True)
class TemperatureFit:
    """The chosen temperature and what it was chosen from."""

    temperature: float
    log_loss: float  #: mean log loss per point at the chosen temperature
    index: int  #: the chosen temperature's index in the grid
    lowest_index: int  #: the index of the lowest loss (the first one on ties)
    grid: tuple  #: the temperatures, ascending
    losses: tuple  #: the mean log loss at each of them

    @property
    def lowest(self) -> tuple[float, float]:
        """(temperature, loss) of the lowest loss."""
        return self.grid[self.lowest_index], self.losses[self.lowest_index]


def fit_temperature(grid: Sequence[float], losses: Sequence[float],
                    tolerance: Optional[float] = None) -> TemperatureFit:
    """Choose a temperature from the mean loss at each temperature of an ascending grid.

    Args:
        grid: the temperatures, strictly ascending.
        losses: the mean log loss at each.
        tolerance: None: the lowest loss (the smallest temperature on ties); a number >= 0:
            the largest temperature whose loss is within it of the lowest (see the module
            docstring for which caller uses which, and why).
    Raises:
        ValueError: an empty or unsorted grid, losses of another length, a NaN loss, or a
            negative or non-finite tolerance.
    """
    temperatures = [float(t) for t in grid]
    values = [float(v) for v in losses]
    if not temperatures:
        raise ValueError("the temperature grid is empty")
    if len(values) != len(temperatures):
        raise ValueError(f"{len(values)} losses for a grid of {len(temperatures)} temperatures")
    if any(b <= a for a, b in zip(temperatures, temperatures[1:])):
        raise ValueError(f"the temperature grid must be strictly ascending, got {temperatures}")
    if any(math.isnan(v) for v in values):
        raise ValueError("a loss of the temperature grid is NaN")
    lowest = int(np.argmin(values))
    if tolerance is None:
        chosen = lowest
    else:
        if not (math.isfinite(tolerance) and tolerance >= 0):
            raise ValueError(f"tolerance must be a finite number >= 0, got {tolerance}")
        chosen = max(i for i, v in enumerate(values) if v <= values[lowest] + tolerance)
    return TemperatureFit(temperatures[chosen], values[chosen], chosen, lowest, tuple(temperatures), tuple(values))
