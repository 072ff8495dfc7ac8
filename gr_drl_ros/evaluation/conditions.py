"""The condition grammar of the sweep: which observations the observer receives.

A condition is an observability (by sampling rate or by sensor failure) and optionally a noise
kind at a signal-to-noise ratio on some observation channels. Conditions have names
(``sampling-50``, ``failure-10``, ``gaussian-10db-100``, ``laplace-20db-50-scan``) that the
command line, the JSON and the tables share. Candidate goals given on the command line
(``x,y;x,y`` or ``name:x,y;...``) are parsed here too. No rclpy.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

OBSERVABILITIES = (0.05, 0.1, 0.3, 0.5, 1.0)
SNRS_DB = (10.0, 50.0, 80.0)
NOISES = ("gaussian", "laplace", "poisson")
CHANNELS = ("pose", "scan", "cmd")


@dataclass(frozen=True)
class Condition:
    """One observation condition of the sweep."""

    name: str
    mode: str = "sampling"  #: ``sampling`` or ``failure``
    observability: float = 1.0
    noise: str = "none"
    snr_db: float = 50.0
    channels: tuple = CHANNELS  #: which observation channels get the noise

    def filter_config(self, seed: int):
        """The :class:`gr_drl_ros.core.filters.FilterConfig` of this condition with ``seed``."""
        from gr_drl_ros.core.filters import FilterConfig

        return FilterConfig(observability=self.observability, mode=self.mode, noise=self.noise,
                            snr_db=self.snr_db, seed=seed, channels=tuple(self.channels))

    @property
    def key(self) -> tuple:
        """Conditions with equal keys deliver identical observations (computed once)."""
        if self.is_clean:
            return ("clean",)
        return (self.mode, self.observability, self.noise, self.snr_db if self.noise != "none" else None,
                tuple(self.channels))

    @property
    def is_clean(self) -> bool:
        """Full observability and no noise: every observation, exactly as the agent saw it."""
        return self.observability >= 1.0 and self.noise == "none"


def percent(fraction: float) -> str:
    """``0.05`` -> ``"5"``: the percentage as condition names write it."""
    return f"{int(round(fraction * 100))}"


#: the conditions that count as full observability, in the order a sweep may name them
CLEAN_CONDITIONS = ("sampling-100", "failure-100")


def is_noise_condition(name: str) -> bool:
    """Whether a condition name is one of the noise conditions (Table 2 rather than Table 1)."""
    return any(noise in name for noise in NOISES)


def standard_conditions() -> list[Condition]:
    """The paper's conditions: observability by sampling and by failure, then noise."""
    out = [Condition(f"{mode}-{percent(p)}", mode, p) for mode in ("sampling", "failure") for p in OBSERVABILITIES]
    out += [Condition(f"{noise}-{int(snr)}db-{percent(p)}", "sampling", p, noise, snr)
            for noise in NOISES for p in (1.0, 0.5) for snr in SNRS_DB]
    return out


_OBSERVABILITY_NAME = re.compile(r"^(sampling|failure)-(\d+)$")
_NOISE_NAME = re.compile(r"^(gaussian|laplace|poisson)-(-?\d+(?:\.\d+)?)db-(\d+)"
                         r"(?:-((?:pose|scan|cmd)(?:\+(?:pose|scan|cmd))*))?$")


def condition_from_name(name: str) -> Condition:
    """A condition from its name: ``sampling-P``, ``failure-P`` or ``NOISE-Sdb-P`` with an
    optional ``-CHANNELS`` suffix (``pose``, ``scan``, ``cmd`` joined by ``+``; default all),
    P in percent (1..100), e.g. ``gaussian-10db-100-scan``.

    Raises:
        ValueError: a name of another shape or a percentage outside 1..100.
    """
    match = _OBSERVABILITY_NAME.match(name)
    if match:
        pct = int(match.group(2))
        if 1 <= pct <= 100:
            return Condition(name, match.group(1), pct / 100.0)
    match = _NOISE_NAME.match(name)
    if match:
        pct = int(match.group(3))
        if 1 <= pct <= 100:
            channels = tuple(match.group(4).split("+")) if match.group(4) else CHANNELS
            return Condition(name, "sampling", pct / 100.0, match.group(1), float(match.group(2)), channels)
    known = ", ".join(c.name for c in standard_conditions())
    raise ValueError(f"unknown condition '{name}' (known: all, observability, noise, {known}, or any "
                     "sampling-P, failure-P, NOISE-Sdb-P[-pose+scan+cmd] with P in 1..100)")


def parse_conditions(spec: str) -> list[Condition]:
    """``all``, ``observability``, ``noise`` or a comma list of condition names
    (``sampling-50``, ``failure-10``, ``gaussian-10db-100``, ``laplace-20db-50-scan`` ...).

    Raises:
        ValueError: an unknown name (the message lists the known ones).
    """
    standard = standard_conditions()
    out: list[Condition] = []
    for token in [t.strip() for t in spec.split(",") if t.strip()]:
        if token == "all":
            out += standard
        elif token == "observability":
            out += [c for c in standard if c.noise == "none"]
        elif token == "noise":
            out += [c for c in standard if c.noise != "none"]
        else:
            out.append(condition_from_name(token))
    seen, unique = set(), []
    for c in out:
        if c.name not in seen:
            seen.add(c.name)
            unique.append(c)
    if not unique:
        raise ValueError(f"no conditions in '{spec}'")
    return unique


def parse_goals(spec: str):
    """``x,y;x,y;...`` (named G1..Gn) or ``name:x,y;...`` -> a tuple of world goals.

    Raises:
        ValueError: naming the bad entry.
    """
    from sim_bridge.world_config import Goal

    goals = []
    for i, token in enumerate([t.strip() for t in spec.split(";") if t.strip()]):
        name, _, xy = token.rpartition(":")
        try:
            x, y = (float(v) for v in xy.split(","))
        except ValueError:
            raise ValueError(f"goal {i + 1} '{token}': expected x,y or name:x,y") from None
        if not (math.isfinite(x) and math.isfinite(y)):
            raise ValueError(f"goal {i + 1} '{token}': coordinates must be finite")
        goals.append(Goal(name or f"G{i + 1}", x, y))
    if not goals:
        raise ValueError(f"no goals in '{spec}'")
    return tuple(goals)


def filter_seed(trial_seed: int, condition_index: int) -> int:
    """The filter seed of one (trial, condition): shared by every recogniser, so all of them
    see the same observations, and different across conditions and trials."""
    return (int(trial_seed) * 1009 + condition_index * 7919 + 17) % (2**31 - 1)
