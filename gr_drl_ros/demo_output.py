"""What the ``demo`` command shows and writes: the live terminal line, the log of the estimates
received (and ``posteriors.csv``), the summary line with the recognition time, and
``demo.png`` (the map with the trajectory beside the posterior of each goal over time). No
rclpy: :mod:`gr_drl_ros.demo` feeds it what its node heard.
"""

from __future__ import annotations

import csv
import math
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional, Sequence

import numpy as np


def format_line(t: float, names: Sequence[str], probs: Sequence[float], true_name: Optional[str]) -> str:
    """The live terminal line: ``t=12.3s  G1 0.02 | G2 0.88* | ...   true=G2`` (* = argmax)."""
    best = int(np.argmax(probs)) if len(probs) else -1
    cells = [f"{n} {p:.2f}{'*' if i == best else ''}" for i, (n, p) in enumerate(zip(names, probs))]
    return f"t={t:5.1f}s  " + " | ".join(cells) + f"   true={true_name or '?'}"


@dataclass
class PosteriorLog:
    """The estimates received, in arrival order: observation time, goal ids, posterior."""

    times: list = field(default_factory=list)
    names: list = field(default_factory=list)  #: goal ids in the order of first appearance
    rows: list = field(default_factory=list)  #: dict name -> probability, one per estimate

    def add(self, t: float, names: Sequence[str], probs: Sequence[float]) -> None:
        for n in names:
            if n not in self.names:
                self.names.append(n)
        self.times.append(float(t))
        self.rows.append({n: float(p) for n, p in zip(names, probs)})

    def matrix(self) -> np.ndarray:
        """(K, G) posteriors over :attr:`names`; NaN where a goal was not in that estimate."""
        return np.array([[r.get(n, math.nan) for n in self.names] for r in self.rows], dtype=float
                        ).reshape(len(self.rows), len(self.names))

    def write_csv(self, path: Path, true_name: Optional[str]) -> None:
        """``t,<goal ids...>,best,true`` one row per estimate (t = observation time in sim s)."""
        m = self.matrix()
        with open(path, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["t", *self.names, "best", "true"])
            for t, row in zip(self.times, m):
                best = self.names[int(np.nanargmax(row))] if np.any(np.isfinite(row)) else ""
                w.writerow([f"{t:.3f}", *("" if math.isnan(p) else f"{p:.6f}" for p in row), best,
                            true_name or ""])


@dataclass
class Summary:
    true_name: Optional[str]
    final_name: Optional[str]
    final_p: float
    recognition_s: float  #: sim seconds since the start, NaN if never
    recognition_frac: float
    convergence_s: float  #: sim seconds after which the argmax stays right, NaN if it ends wrong
    reached: bool
    duration_s: float  #: sim seconds from the start to the goal (or to the last estimate)
    estimates: int

    def line(self) -> str:
        rt = ("never" if math.isnan(self.recognition_s)
              else f"{self.recognition_s:.1f} s ({100 * self.recognition_frac:.0f}% of the trajectory)")
        fin = f"{self.final_name} (p={self.final_p:.2f})" if self.final_name else "none (no estimates)"
        verdict = ("correct" if self.final_name == self.true_name else "wrong") if self.final_name else "n/a"
        arrived = f"reached in {self.duration_s:.1f} s" if self.reached else "not reached"
        conv = "" if math.isnan(self.convergence_s) else f", right from {self.convergence_s:.1f} s on"
        return (f"summary: true goal {self.true_name} ({arrived}); final estimate {fin}, {verdict}; "
                f"recognised (3 consecutive updates right) at {rt}{conv}; {self.estimates} estimates")


def summarise(log: PosteriorLog, true_name: Optional[str], reached: bool, duration_s: float) -> Summary:
    """Final estimate and recognition time (:func:`gr_drl_ros.core.metrics.recognition_time`)."""
    from gr_drl_ros.core.metrics import Trace, convergence_point, recognition_time

    if not log.rows:
        return Summary(true_name, None, math.nan, math.nan, math.nan, math.nan, reached, duration_s, 0)
    m = np.nan_to_num(log.matrix(), nan=0.0)
    final = int(np.argmax(m[-1]))
    rec_s = rec_f = conv_s = math.nan
    dur = duration_s if duration_s > 0 else max(log.times[-1], 1e-9)
    if true_name in log.names:
        tr = Trace(np.asarray(log.times), m, log.names.index(true_name), dur)
        rec_s, rec_f = recognition_time(tr)
        conv_s, _ = convergence_point(tr)
    return Summary(true_name, log.names[final], float(m[-1, final]), rec_s, rec_f, conv_s, reached, dur,
                   len(log.rows))


def plot(cfg, trajectory: np.ndarray, scan: Optional[np.ndarray], log: PosteriorLog, true_name: Optional[str],
         summary: Summary, path: Path) -> None:
    """``path``: the map (left, drawn by :func:`sim_bridge.render.render_world`: obstacles, goals
    shaded by the final posterior, the trajectory, the robot and its last scan) and the
    posterior of each goal over time (right).

    Args:
        trajectory: (N, 3) x, y, yaw from ``odom``.
        scan: the last laser ranges, or None.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.image import imread

    from sim_bridge.render import render_world

    final = None
    if log.rows:
        final = {n: log.rows[-1].get(n, 0.0) for n in (g.name for g in cfg.goals)}
    pose = tuple(trajectory[-1]) if len(trajectory) else None
    if scan is not None and (pose is None or len(scan) != cfg.laser.beams):
        scan = None
    with tempfile.TemporaryDirectory() as d:
        map_png = render_world(cfg, Path(d) / "map.png", pose=pose, scan=scan,
                               trajectory=trajectory[:, :2] if len(trajectory) else None, goals=cfg.goals,
                               posterior=final, title=f"{cfg.name}: true goal {true_name}, final posterior")
        img = imread(map_png)

    fig = Figure(figsize=(14, 6.4), dpi=110)
    FigureCanvasAgg(fig)
    ax, bx = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1, 1.15]})
    ax.imshow(img)
    ax.axis("off")
    if log.rows:
        m = log.matrix()
        t = np.asarray(log.times)
        for i, n in enumerate(log.names):
            bx.plot(t, m[:, i], color=f"C{i % 10}", lw=3 if n == true_name else 1.4,
                    label=n + (" (true)" if n == true_name else ""))
        if not math.isnan(summary.recognition_s):
            bx.axvline(summary.recognition_s, color="k", ls=":", label=f"recognised at {summary.recognition_s:.1f} s")
        if not math.isnan(summary.convergence_s):
            bx.axvspan(summary.convergence_s, t[-1], color="C2", alpha=0.08, label="argmax right from here on")
        if summary.reached:
            bx.axvline(summary.duration_s, color="0.5", ls="--", label=f"goal reached at {summary.duration_s:.1f} s")
        bx.legend(fontsize=9)
    else:
        bx.text(0.5, 0.5, "no goal_estimate received", ha="center", va="center", transform=bx.transAxes)
    bx.set_ylim(-0.02, 1.02)
    bx.set_xlim(left=0.0)
    bx.set_xlabel("sim time (s)")
    bx.set_ylabel("P(goal | observations)")
    bx.set_title("goal_estimate: posterior of each candidate goal")
    bx.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path)
