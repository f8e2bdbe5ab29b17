"""Built-in spin-rate profiles, evaluated on arrays of time (offline) or one time (node)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..model.errors import ParameterError
from ..model.parameters import check_finite

__all__ = ["PROFILE_KINDS", "RateProfile"]

PROFILE_KINDS = ("none", "constant", "step", "sine", "ramp")
# Shortest period: stamps have 1 ns resolution, and above it t / period stays finite for any
# t below 1e299 s (a subnormal period overflows the phase: sin(inf) raises, inf % 1 is NaN).
MIN_PERIOD_S = 1e-9


@dataclass(frozen=True)
class RateProfile:
    """rate(t) = offset + amplitude * shape(t / period), rad/s; t in seconds.

    Shapes: ``none`` 0 (no built-in motion: the rate is 0 everywhere, offset included);
    ``constant`` 1; ``step`` 0 for the first half of each period, 1 for the second (a
    repeated step); ``sine`` sin(2 pi t / period); ``ramp`` a sawtooth from 0 to 1 over
    each period.
    """

    kind: str = "none"
    amplitude_rad_s: float = 1.0
    period_s: float = 10.0
    offset_rad_s: float = 0.0

    def __post_init__(self) -> None:
        if self.kind not in PROFILE_KINDS:
            raise ParameterError(f"profile={self.kind!r}; allowed: {', '.join(PROFILE_KINDS)}")
        object.__setattr__(
            self,
            "amplitude_rad_s",
            check_finite("profile_amplitude", self.amplitude_rad_s, unit="rad/s"),
        )
        object.__setattr__(
            self, "offset_rad_s", check_finite("profile_offset", self.offset_rad_s, unit="rad/s")
        )
        object.__setattr__(
            self, "period_s", check_finite("profile_period", self.period_s, unit="s", positive=True)
        )
        if self.period_s < MIN_PERIOD_S:
            raise ParameterError(
                f"profile_period={self.period_s:g} s is too short; allowed: >= {MIN_PERIOD_S:g} s"
            )
        # |rate| <= |offset| + |amplitude|: finite when this sum is.
        if not math.isfinite(abs(self.offset_rad_s) + abs(self.amplitude_rad_s)):
            raise ParameterError(
                f"profile_offset={self.offset_rad_s:g} rad/s with profile_amplitude="
                f"{self.amplitude_rad_s:g} rad/s overflows; allowed: |offset| + |amplitude| "
                "finite"
            )

    def __call__(self, t_s: ArrayLike) -> NDArray[np.float64]:
        """Rate (rad/s) at each time (s), vectorised."""
        t = np.asarray(t_s, dtype=float)
        phase = t / self.period_s
        if self.kind == "none":
            return np.zeros_like(t)
        if self.kind == "constant":
            shape = np.ones_like(t)
        elif self.kind == "step":
            shape = (np.mod(phase, 1.0) >= 0.5).astype(float)
        elif self.kind == "sine":
            shape = np.sin(2.0 * np.pi * phase)
        else:
            shape = np.mod(phase, 1.0)
        return np.asarray(self.offset_rad_s + self.amplitude_rad_s * shape)

    def at(self, t_s: float) -> float:
        """Rate (rad/s) at one time (s); the node's per-sample path, no numpy."""
        phase = t_s / self.period_s
        if self.kind == "none":
            return 0.0
        if self.kind == "constant":
            shape = 1.0
        elif self.kind == "step":
            shape = 1.0 if phase % 1.0 >= 0.5 else 0.0
        elif self.kind == "sine":
            shape = math.sin(2.0 * math.pi * phase)
        else:
            shape = phase % 1.0
        return self.offset_rad_s + self.amplitude_rad_s * shape
