"""One observer update: what the recogniser receives at one control step.

Shared by the observation filters (which thin and perturb the stream) and the recogniser (which
scores it), so neither depends on the other.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterable

import numpy as np

from gr_drl_ros.core.state import StateSpec


@dataclass(frozen=True, eq=False)
class Observation:
    """One observer update (one control step). Compared by identity (it holds an array).

    Attributes:
        t: observation time in seconds (sim time of the pose/scan used).
        pose: (x, y, yaw) of the robot.
        ranges: (beams,) laser ranges in metres; inf (or NaN) means no return.
        prev_cmd: (v, omega) in force before this step (SI units).
        cmd: (v, omega) chosen at this step (SI units): the observed action.
    """

    t: float
    pose: tuple
    ranges: np.ndarray
    prev_cmd: tuple
    cmd: tuple

    def validate(self, spec: StateSpec) -> None:
        """Raise ``ValueError`` naming the field and value if this cannot be scored."""
        if not math.isfinite(float(self.t)):
            raise ValueError(f"observation time t={self.t!r} is not finite")
        for name, val, n in (("pose", self.pose, 3), ("prev_cmd", self.prev_cmd, 2), ("cmd", self.cmd, 2)):
            arr = np.asarray(val, dtype=np.float64)
            if arr.shape != (n,):
                raise ValueError(f"observation {name} has shape {arr.shape}, expected ({n},)")
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"observation {name}={tuple(arr.tolist())} is not finite")
        r = np.asarray(self.ranges)
        if r.ndim != 1 or r.shape[0] != spec.beams:
            raise ValueError(f"observation scan has {r.size} beams (shape {r.shape}), "
                             f"the model expects {spec.beams}")


def observations_to_arrays(observations: Iterable[Observation]) -> dict:
    """Stack observations into the arrays :func:`score_batch` takes (``t``, ``ranges``,
    ``poses``, ``prev_cmds``, ``cmds``)."""
    obs = list(observations)
    return {
        "t": np.array([o.t for o in obs], dtype=np.float64),
        "ranges": np.stack([np.asarray(o.ranges, dtype=np.float64) for o in obs]),
        "poses": np.array([o.pose for o in obs], dtype=np.float64),
        "prev_cmds": np.array([o.prev_cmd for o in obs], dtype=np.float64),
        "cmds": np.array([o.cmd for o in obs], dtype=np.float64),
    }
