"""Observation filters: what the observer receives of the agent's clean data (design section 4).
Seeded, the same online (one observation at a time, :class:`ObservationFilter`) and offline
(whole trajectories, :func:`filter_arrays`). No rclpy, no message types.

Delivery (``observability`` = p in (0, 1]):

- ``sampling``: a fraction p of the observations is delivered, spread uniformly: step i is
  delivered when floor((i + 1) p + phi) > floor(i p + phi) with a seeded phase phi in [0, 1),
  so over any n steps n p +- 1 are delivered, 1/p apart (rounded).
- ``failure``: sensor failures; the same fraction 1 - p is missing, but in contiguous outages.
  Up and down periods alternate with geometric lengths (the memoryless, discrete renewal
  process), mean outage ``outage_steps`` and mean up time ``outage_steps p / (1 - p)``; when
  that would be below one step the up time is one step and the mean outage (1 - p) / p. The
  long-run delivered fraction is p; over a short episode it varies (outages are long), so the
  offline :func:`delivery_mask` also offers ``exact=True``: exactly round((1 - p) n) steps
  missing, cut into about (1 - p) n / outage_steps outages placed at random.

Noise (``noise`` = ``gaussian``, ``laplace`` or ``poisson`` at ``snr_db``), per channel, on
the channels named in ``channels``:

- ``pose``: x, y and yaw are three channels (yaw is wrapped to (-pi, pi] after the noise);
- ``scan``: all finite beams together are one channel; beams with no return (inf) stay inf and
  noisy ranges are clipped at 0;
- ``cmd``: v and omega of the observed command and, as separate draws, of the previous
  command, each a channel.

SNR = 10 log10(Ps / Pn). Ps is the *running* mean square of the channel over the observations
offered so far, the current one included (the online observer cannot know the whole
episode); the offline functions compute the same running estimate (``power="running"``,
default, so online == offline) or the mean square over the whole episode
(``power="episode"``). Pn = Ps 10^(-snr_db / 10). Gaussian noise has variance Pn; Laplace
noise scale b = sqrt(Pn / 2) (variance 2 b^2 = Pn). Poisson noise is shot noise:
y = sign(s) c Poisson(|s| / c), whose mean is s and variance c |s|; the scale
c = Pn / mean|s| (running mean of |s|) makes the average noise power equal to Pn.
Note the mean square of a position depends on where the map origin is: that is what SNR on
an absolute coordinate means (documented, not hidden).

Seeding: ``seed`` spawns one generator per stream (delivery, pose, scan, prev_cmd, cmd);
every offered observation draws its noise whether delivered or not, so the online filter and
the offline arrays see identical draws and one seed reproduces a run.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Optional

import numpy as np

from gr_drl_ros.core.observation import Observation

MODES = ("sampling", "failure")
NOISES = ("none", "gaussian", "laplace", "poisson")
CHANNELS = ("pose", "scan", "cmd")
POWERS = ("running", "episode")
_STREAMS = ("delivery", "pose", "scan", "prev_cmd", "cmd")


@dataclass(frozen=True)
class FilterConfig:
    """What the observer receives.

    Attributes:
        observability: fraction p in (0, 1] of observations delivered.
        mode: ``sampling`` (spread uniformly) or ``failure`` (contiguous outages).
        noise: ``none``, ``gaussian``, ``laplace`` or ``poisson``.
        snr_db: signal-to-noise ratio in dB (finite).
        seed: seeds every stream.
        channels: which of ``pose``, ``scan``, ``cmd`` get noise.
        outage_steps: mean outage length in observations (``failure``), >= 1.
    """

    observability: float = 1.0
    mode: str = "sampling"
    noise: str = "none"
    snr_db: float = 50.0
    seed: int = 0
    channels: tuple = CHANNELS
    outage_steps: float = 10.0

    def __post_init__(self):
        p = self.observability
        if not (isinstance(p, (int, float)) and math.isfinite(p) and 0.0 < p <= 1.0):
            raise ValueError(f"observability={p!r} must be in (0, 1]")
        if self.mode not in MODES:
            raise ValueError(f"mode '{self.mode}' is not one of {', '.join(MODES)}")
        if self.noise not in NOISES:
            raise ValueError(f"noise '{self.noise}' is not one of {', '.join(NOISES)}")
        if not math.isfinite(self.snr_db):
            raise ValueError(f"snr_db={self.snr_db!r} must be finite")
        ch = tuple(self.channels)
        bad = [c for c in ch if c not in CHANNELS]
        if bad:
            raise ValueError(f"noise channel '{bad[0]}' is not one of {', '.join(CHANNELS)}")
        object.__setattr__(self, "channels", ch)
        if not (math.isfinite(self.outage_steps) and self.outage_steps >= 1.0):
            raise ValueError(f"outage_steps={self.outage_steps!r} must be >= 1")
        if int(self.seed) != self.seed or self.seed < 0:
            raise ValueError(f"seed={self.seed!r} must be a non-negative integer")

    @property
    def passthrough(self) -> bool:
        """True when nothing is dropped and no noise is added."""
        return self.observability >= 1.0 and (self.noise == "none" or not self.channels)


def streams(seed: int) -> dict[str, np.random.Generator]:
    """One independent generator per stream (``delivery``, ``pose``, ``scan``, ``prev_cmd``,
    ``cmd``), spawned from ``seed``."""
    children = np.random.SeedSequence(int(seed)).spawn(len(_STREAMS))
    return {name: np.random.default_rng(s) for name, s in zip(_STREAMS, children)}


# ---- delivery ---------------------------------------------------------------------------------

def _period_means(p: float, outage: float) -> tuple[float, float]:
    """Mean up and down lengths of the failure process with long-run up fraction p."""
    up = outage * p / (1.0 - p)
    if up < 1.0:
        return 1.0, (1.0 - p) / p
    return up, outage


class DeliverySchedule:
    """The online delivery decision, one observation at a time."""

    def __init__(self, cfg: FilterConfig, rng: np.random.Generator):
        self.cfg, self.rng = cfg, rng
        self.i = 0
        p = cfg.observability
        if p >= 1.0:
            return
        if cfg.mode == "sampling":
            self.phase = float(rng.random())
        else:
            self.means = _period_means(p, cfg.outage_steps)
            self.up = bool(rng.random() < p)
            self.left = self._draw()

    def _draw(self) -> int:
        m = self.means[0] if self.up else self.means[1]
        return int(self.rng.geometric(1.0 / m))

    def next(self) -> bool:
        """Whether the next observation is delivered."""
        i, p = self.i, self.cfg.observability
        self.i += 1
        if p >= 1.0:
            return True
        if self.cfg.mode == "sampling":
            return math.floor((i + 1) * p + self.phase) > math.floor(i * p + self.phase)
        if self.left == 0:
            self.up = not self.up
            self.left = self._draw()
        self.left -= 1
        return self.up


def delivery_mask(n: int, cfg: FilterConfig, rng: Optional[np.random.Generator] = None,
                  exact: bool = False) -> np.ndarray:
    """Which of n observations are delivered.

    Args:
        n: number of observations.
        cfg: observability and mode.
        rng: the generator to draw from; None = the ``delivery`` stream of ``cfg.seed`` (then
            the mask equals what :class:`ObservationFilter` delivers).
        exact: ``failure`` only: exactly round((1 - p) n) missing, in random outages of mean
            length ``outage_steps`` (does not match the online stream).
    Returns:
        (n,) bool.
    """
    rng = streams(cfg.seed)["delivery"] if rng is None else rng
    p = cfg.observability
    if p >= 1.0 or n == 0:
        return np.ones(n, bool)
    if cfg.mode == "sampling":
        phase = float(rng.random())
        i = np.arange(n)
        return np.floor((i + 1) * p + phase) > np.floor(i * p + phase)
    if not exact:
        sched = DeliverySchedule(cfg, rng)
        return np.array([sched.next() for _ in range(n)], bool)
    missing = int(round((1.0 - p) * n))
    if missing == 0:
        return np.ones(n, bool)
    up_total = n - missing
    k = max(1, int(round(missing / cfg.outage_steps)))
    k = min(k, missing, up_total + 1)
    down = _split(missing, k, rng, positive=True)
    # k outages need k - 1 separating up periods of >= 1 step, plus optional ends
    up = _split(up_total - (k - 1), k + 1, rng, positive=False)
    up[1:-1] += 1
    mask = np.empty(n, bool)
    pos = 0
    for j in range(k):
        mask[pos:pos + up[j]] = True
        pos += up[j]
        mask[pos:pos + down[j]] = False
        pos += down[j]
    mask[pos:] = True
    return mask


def _split(total: int, parts: int, rng: np.random.Generator, positive: bool) -> np.ndarray:
    """``total`` cut into ``parts`` integers (>= 1 each if ``positive``, else >= 0), uniformly."""
    base = 1 if positive else 0
    free = total - base * parts
    cuts = np.sort(rng.integers(0, free + 1, parts - 1)) if parts > 1 else np.zeros(0, int)
    sizes = np.diff(np.concatenate([[0], cuts, [free]])).astype(int)
    return sizes + base


# ---- noise ------------------------------------------------------------------------------------

def _noise_power(signal_power: np.ndarray, snr_db: float) -> np.ndarray:
    return signal_power * 10.0 ** (-snr_db / 10.0)


def _draw(noise: str, x: np.ndarray, pn: np.ndarray, mean_abs: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Noisy x given per-element noise power pn (and mean |s| for Poisson); draws x.size values."""
    if noise == "gaussian":
        return x + rng.standard_normal(x.shape) * np.sqrt(pn)
    if noise == "laplace":
        return x + rng.laplace(0.0, 1.0, x.shape) * np.sqrt(pn / 2.0)
    # poisson shot noise: y = sign(s) c Poisson(|s| / c), c = Pn / mean|s|
    with np.errstate(divide="ignore", invalid="ignore"):
        c = np.where(mean_abs > 0, pn / mean_abs, 0.0)
        lam = np.where((c > 0) & np.isfinite(x), np.abs(x) / np.where(c > 0, c, 1.0), 0.0)
    k = rng.poisson(lam)
    return np.where(c > 0, np.sign(x) * c * k, x)


def add_noise(x: np.ndarray, cfg: FilterConfig, rng: np.random.Generator, whole: bool = False,
              power: str = "running") -> np.ndarray:
    """Noise at ``cfg.snr_db`` on a (T,) or (T, C) channel array (offline).

    Args:
        x: the clean signal over time; non-finite entries stay as they are.
        cfg: noise kind and SNR.
        rng: generator (one draw per element, in row-major order).
        whole: True: all columns form one channel (the scan); False: each column is one.
        power: ``running`` (mean square up to and including each step, as online) or
            ``episode`` (mean square over all of x).
    Returns:
        a float64 array of x's shape.
    """
    if power not in POWERS:
        raise ValueError(f"power '{power}' is not one of {', '.join(POWERS)}")
    x = np.asarray(x, dtype=np.float64)
    if cfg.noise == "none":
        return x.copy()
    x2 = x.reshape(x.shape[0], -1)
    fin = np.isfinite(x2)
    sq = np.where(fin, x2 * x2, 0.0)
    ab = np.where(fin, np.abs(x2), 0.0)
    cnt = fin.astype(np.float64)
    if whole:
        sq, ab, cnt = sq.sum(1, keepdims=True), ab.sum(1, keepdims=True), cnt.sum(1, keepdims=True)
    if power == "running":
        sq, ab, cnt = np.cumsum(sq, 0), np.cumsum(ab, 0), np.cumsum(cnt, 0)
    else:
        sq, ab, cnt = sq.sum(0, keepdims=True), ab.sum(0, keepdims=True), cnt.sum(0, keepdims=True)
    with np.errstate(divide="ignore", invalid="ignore"):
        ps = np.where(cnt > 0, sq / np.maximum(cnt, 1), 0.0)
        ma = np.where(cnt > 0, ab / np.maximum(cnt, 1), 0.0)
    pn = np.broadcast_to(_noise_power(ps, cfg.snr_db), x2.shape)
    ma = np.broadcast_to(ma, x2.shape)
    y = _draw(cfg.noise, x2, pn, ma, rng)
    y = np.where(fin, y, x2)
    return y.reshape(x.shape)


def filter_arrays(poses: np.ndarray, ranges: np.ndarray, prev_cmds: np.ndarray, cmds: np.ndarray,
                  cfg: FilterConfig, exact: bool = False, power: str = "running") -> tuple[np.ndarray, dict]:
    """The offline filter over a whole trajectory; with the defaults it equals feeding the
    observations one by one to :class:`ObservationFilter` (same seed, same draws).

    Args:
        poses (T, 3), ranges (T, beams), prev_cmds (T, 2), cmds (T, 2): clean arrays.
        cfg: the filter.
        exact: see :func:`delivery_mask`.
        power: see :func:`add_noise`.
    Returns:
        (delivered mask (T,), dict with noisy ``poses``, ``ranges``, ``prev_cmds``, ``cmds``).
    """
    st = streams(cfg.seed)
    poses = np.asarray(poses, dtype=np.float64)
    T = poses.shape[0]
    mask = delivery_mask(T, cfg, st["delivery"], exact=exact)
    out = {"poses": poses.copy(), "ranges": np.asarray(ranges, dtype=np.float64).copy(),
           "prev_cmds": np.asarray(prev_cmds, dtype=np.float64).copy(),
           "cmds": np.asarray(cmds, dtype=np.float64).copy()}
    if cfg.noise != "none" and T:
        if "pose" in cfg.channels:
            out["poses"] = _noisy_pose_offline(poses, cfg, st["pose"], power)
        if "scan" in cfg.channels:
            out["ranges"] = add_noise(out["ranges"], cfg, st["scan"], whole=True, power=power)
            out["ranges"] = np.where(np.isfinite(out["ranges"]), np.maximum(out["ranges"], 0.0), out["ranges"])
        if "cmd" in cfg.channels:
            out["prev_cmds"] = add_noise(out["prev_cmds"], cfg, st["prev_cmd"], power=power)
            out["cmds"] = add_noise(out["cmds"], cfg, st["cmd"], power=power)
    return mask, out


def _noisy_pose_offline(poses: np.ndarray, cfg: FilterConfig, rng: np.random.Generator, power: str) -> np.ndarray:
    # x, y, yaw drawn together per step (row-major), yaw wrapped afterwards
    y = add_noise(poses, cfg, rng, power=power)
    y[:, 2] = np.arctan2(np.sin(y[:, 2]), np.cos(y[:, 2]))
    return y


class _RunningPower:
    """Running mean square and mean |s| of a channel group (per column, or all-in-one)."""

    def __init__(self, width: int, whole: bool):
        self.whole = whole
        n = 1 if whole else width
        self.sq = np.zeros(n)
        self.ab = np.zeros(n)
        self.cnt = np.zeros(n)

    def add(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        fin = np.isfinite(x)
        sq = np.where(fin, x * x, 0.0)
        ab = np.where(fin, np.abs(x), 0.0)
        if self.whole:
            self.sq += sq.sum()
            self.ab += ab.sum()
            self.cnt += fin.sum()
        else:
            self.sq += sq
            self.ab += ab
            self.cnt += fin
        with np.errstate(divide="ignore", invalid="ignore"):
            ps = np.where(self.cnt > 0, self.sq / np.maximum(self.cnt, 1), 0.0)
            ma = np.where(self.cnt > 0, self.ab / np.maximum(self.cnt, 1), 0.0)
        return np.broadcast_to(ps, x.shape), np.broadcast_to(ma, x.shape)


class ObservationFilter:
    """The online filter: ``apply(obs) -> Observation | None`` (None = not delivered).

    Every offered observation advances the delivery schedule and draws its noise, delivered or
    not, so the sequence equals :func:`filter_arrays` for the same seed.
    """

    def __init__(self, cfg: FilterConfig = FilterConfig()):
        self.cfg = cfg
        self.reset()

    def reset(self) -> None:
        """Restart every stream from the seed (a new episode)."""
        self._st = streams(self.cfg.seed)
        self._sched = DeliverySchedule(self.cfg, self._st["delivery"])
        self._power: dict[str, _RunningPower] = {}
        self.offered = 0
        self.delivered = 0

    def _noisy(self, name: str, x: np.ndarray, whole: bool = False) -> np.ndarray:
        x = np.asarray(x, dtype=np.float64)
        rp = self._power.get(name)
        if rp is None:
            rp = self._power[name] = _RunningPower(x.size, whole)
        ps, ma = rp.add(x)
        y = _draw(self.cfg.noise, x, _noise_power(ps, self.cfg.snr_db), ma, self._st[name])
        return np.where(np.isfinite(x), y, x)

    def apply(self, obs: Observation) -> Optional[Observation]:
        """The observation as the observer receives it, or None when it is not delivered."""
        self.offered += 1
        deliver = self._sched.next()
        c = self.cfg
        if c.noise != "none":
            changes = {}
            if "pose" in c.channels:
                p = self._noisy("pose", np.asarray(obs.pose, dtype=np.float64))
                p[2] = math.atan2(math.sin(p[2]), math.cos(p[2]))
                changes["pose"] = tuple(float(v) for v in p)
            if "scan" in c.channels:
                r = self._noisy("scan", np.asarray(obs.ranges, dtype=np.float64), whole=True)
                changes["ranges"] = np.where(np.isfinite(r), np.maximum(r, 0.0), r)
            if "cmd" in c.channels:
                changes["prev_cmd"] = tuple(float(v) for v in self._noisy("prev_cmd", obs.prev_cmd))
                changes["cmd"] = tuple(float(v) for v in self._noisy("cmd", obs.cmd))
            obs = dataclasses.replace(obs, **changes)
        if not deliver:
            return None
        self.delivered += 1
        return obs
