"""The IEEE Std 952 noise terms of a gyro's rate from its overlapping Allan deviation (ROS-free).

* :func:`overlapping_adev`: the overlapping Allan deviation at octave-spaced averaging times
  tau = m tau0 (m = 1, 2, 4, ...), as ``allantools.oadev(..., data_type="freq",
  taus="octave")`` computes it (the tests hold the two against each other), in slices so
  that hours of 1 kHz samples need one array of their size. :class:`AllanAccumulator`
  collects a rate stream block by block for it.
* :func:`fit_ieee952`: the three terms IEEE Std 952-1997 (Annex C) reads off the curve.
  Only points with at least ``MIN_CLUSTERS`` independent clusters (record length / tau)
  are used; each point's local slope is the mean of the slopes of its two neighbouring
  segments (log-log, one segment at the ends).

  - Angle random walk N: sigma = N / sqrt(tau). A line of slope -1/2 is fitted (in log
    space, slope fixed) through the points whose local slope lies within ``SLOPE_TOL``
    of -1/2 (at least ``MIN_REGION_POINTS`` of them), and read at tau = 1 s. Units
    rad/s/sqrt(Hz); deg/sqrt(h) = N * 180/pi * 60.
  - Bias instability B: the flat floor of the curve, sigma_min = sqrt(2 ln 2 / pi) B =
    0.664 B for a 1/f rate noise, so B = sigma_min / 0.664. The floor is the lowest of
    the points the curve arrives at flattened, by a segment of slope at least -1/2 +
    ``FLOOR_RISE``, beyond the start of the -1/2 region (a minimum that the -1/2 line
    still runs into is the end of the record, not a floor; below the -1/2 region the
    curve flattens because the trackers' bandwidth correlates the noise).
  - Rate random walk K: sigma = K sqrt(tau / 3). A line of slope +1/2 is fitted through
    the points whose local slope lies within ``SLOPE_TOL`` of +1/2 (at least
    ``MIN_REGION_POINTS``, beyond the start of the -1/2 region), and read at tau = 3 s.
    Units rad/s/sqrt(s), which is rad/s^2/sqrt(Hz), Kalibr's ``gyroscope_random_walk``.

  A term is None when the data shows no such region (a record too short for the floor
  or the random walk to appear among the reliable points, or a noise that has none).
* The grade of the fitted terms comes from :mod:`cberb_ros.sensor.grades`, the one table
  the Allan report and the noise budget share.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from .grades import arw_deg_per_sqrt_h, bias_deg_per_h, grade

__all__ = [
    "BIAS_INSTABILITY_FACTOR",
    "FLOOR_RISE",
    "MIN_CLUSTERS",
    "MIN_REGION_POINTS",
    "SLOPE_TOL",
    "AllanAccumulator",
    "AllanCurve",
    "NoiseFit",
    "fit_ieee952",
    "overlapping_adev",
]

FloatArray = npt.NDArray[np.float64]

# sigma of the flat floor of a 1/f rate noise over its bias instability B (IEEE Std 952).
BIAS_INSTABILITY_FACTOR = math.sqrt(2.0 * math.log(2.0) / math.pi)  # 0.6643
# A point is used in the fit when the record holds this many independent clusters of it.
MIN_CLUSTERS = 16
# How close a local slope must be to -1/2 (or +1/2) to count as that region.
SLOPE_TOL = 0.15
# How far above -1/2 the slope arriving at a point must be for it to be on the floor.
FLOOR_RISE = 0.25
# A -1/2 or +1/2 region needs this many points (one point is the scatter of the tail).
MIN_REGION_POINTS = 2
# Phase samples per slice of the Allan sums (bounds the temporaries).
_SLICE = 1 << 20


# --- the Allan deviation ------------------------------------------------------------------


@dataclass(frozen=True)
class AllanCurve:
    """Overlapping Allan deviation at octave taus.

    ``count`` is the number of overlapping clusters of each point (N + 1 - 2m, as
    allantools reports it); ``reliable`` marks the points the fit uses.
    """

    tau_s: FloatArray
    adev: FloatArray
    count: npt.NDArray[np.int64]
    samples: int
    rate_hz: float

    @property
    def reliable(self) -> npt.NDArray[np.bool_]:
        """Points with at least ``MIN_CLUSTERS`` independent clusters."""
        m = np.rint(self.tau_s * self.rate_hz)
        return np.asarray((self.samples / np.maximum(m, 1)) >= MIN_CLUSTERS) & (self.adev > 0)


def _octave_m(n_phase: int) -> npt.NDArray[np.int64]:
    """allantools' octave averaging factors for ``n_phase`` phase points (N + 1)."""
    maxn = int(np.floor(np.log2(n_phase)))
    m = np.unique(np.round(np.logspace(0, maxn, maxn + 1, base=2.0)).astype(np.int64))
    return m[(m > 0) & (m < n_phase)]


def overlapping_adev(rate: npt.ArrayLike, rate_hz: float) -> AllanCurve:
    """Overlapping Allan deviation of a rate sampled at ``rate_hz`` (octave taus).

    Raises:
        ValueError: Fewer than 3 finite samples, or a rate that is not positive.
    """
    y = np.asarray(rate, dtype=np.float64)
    y = y[np.isfinite(y)]
    buf = np.empty(y.size + 1, np.float64)
    buf[1:] = y
    return _adev_in_place(buf, rate_hz)


def _adev_in_place(buf: FloatArray, rate_hz: float) -> AllanCurve:
    """The curve of the rates in ``buf[1:]``; ``buf`` becomes their phase (no other copy)."""
    if not (math.isfinite(rate_hz) and rate_hz > 0):
        msg = f"rate_hz={rate_hz!r}; allowed: a finite rate > 0"
        raise ValueError(msg)
    n = int(buf.size) - 1
    if n < 3:
        msg = f"{max(n, 0)} samples; the Allan deviation needs at least 3"
        raise ValueError(msg)
    tau0 = 1.0 / rate_hz
    # Phase x_0 = 0, x_k = tau0 * sum of the first k rates, the mean removed first (as
    # allantools does, for precision), built where the rates are.
    y = buf[1:]
    y -= float(np.mean(y))
    np.cumsum(y, out=y)
    buf[0] = 0.0
    buf *= tau0
    x = buf
    ms = _octave_m(n + 1)
    taus, devs, counts = [], [], []
    for m in ms.tolist():
        count = n + 1 - 2 * m
        if count <= 1:
            continue
        total = 0.0
        for a in range(0, count, _SLICE):
            b = min(count, a + _SLICE)
            d = x[a + 2 * m : b + 2 * m] - 2.0 * x[a + m : b + m] + x[a:b]
            # einsum, not np.dot: a threaded BLAS costs milliseconds a call on a busy host.
            total += float(np.einsum("i,i->", d, d))
        devs.append(math.sqrt(total / (2.0 * count)) / (m * tau0))
        taus.append(m * tau0)
        counts.append(count)
    return AllanCurve(
        tau_s=np.array(taus, np.float64),
        adev=np.array(devs, np.float64),
        count=np.array(counts, np.int64),
        samples=n,
        rate_hz=float(rate_hz),
    )


class AllanAccumulator:
    """A rate stream collected block by block (finite values only), then its Allan curve.

    The values are kept one slot into the buffer, so that the curve builds the phase in
    place: 8 bytes a sample in all.

    Args:
        capacity: Expected number of samples (the buffer grows beyond it when needed).
    """

    def __init__(self, capacity: int = 1 << 16) -> None:
        self._data = np.empty(max(16, int(capacity)) + 1, np.float64)
        self._n = 0

    def __len__(self) -> int:
        """Samples collected."""
        return self._n

    def add(self, values: npt.ArrayLike) -> None:
        """Append the finite ones of ``values``."""
        v = np.asarray(values, dtype=np.float64)
        v = v[np.isfinite(v)]
        need = self._n + v.size + 1
        if need > self._data.size:
            grown = np.empty(max(need, int(self._data.size * 1.5)), np.float64)
            grown[: self._n + 1] = self._data[: self._n + 1]
            self._data = grown
        self._data[self._n + 1 : need] = v
        self._n += v.size

    def curve(self, rate_hz: float) -> AllanCurve | None:
        """The curve of what was collected (None below 8 samples); the buffer is used up."""
        if self._n < 8:
            return None
        buf, self._data, n = self._data, np.empty(17), self._n
        self._n = 0
        return _adev_in_place(buf[: n + 1], rate_hz)


# --- the IEEE Std 952 fit -------------------------------------------------------------------


@dataclass(frozen=True)
class NoiseFit:
    """The IEEE Std 952 terms read off an Allan curve (None: not in the data)."""

    arw_rad_s_per_sqrt_hz: float | None
    bias_instability_rad_s: float | None
    rate_random_walk_rad_s_per_sqrt_s: float | None
    arw_tau_s: tuple[float, float] | None = None  # tau range of the -1/2 region used
    floor_tau_s: float | None = None  # tau of the floor
    rrw_tau_s: tuple[float, float] | None = None  # tau range of the +1/2 region used

    @property
    def arw_deg_per_sqrt_h(self) -> float | None:
        """N in deg/sqrt(h)."""
        n = self.arw_rad_s_per_sqrt_hz
        return None if n is None else arw_deg_per_sqrt_h(n)

    @property
    def bias_instability_deg_per_h(self) -> float | None:
        """B in deg/h."""
        b = self.bias_instability_rad_s
        return None if b is None else bias_deg_per_h(b)

    @property
    def grade(self) -> str | None:
        """:func:`grade` of N and B (None when neither is in the data)."""
        if self.arw_rad_s_per_sqrt_hz is None and self.bias_instability_rad_s is None:
            return None
        return grade(self.arw_deg_per_sqrt_h, self.bias_instability_deg_per_h)

    def as_dict(self) -> dict[str, float | str | None]:
        """The JSON keys of ``cberb allan`` (and of replay's ``allan`` object)."""
        return {
            "arw_rad_s_per_sqrt_hz": self.arw_rad_s_per_sqrt_hz,
            "arw_deg_per_sqrt_h": self.arw_deg_per_sqrt_h,
            "bias_instability_rad_s": self.bias_instability_rad_s,
            "bias_instability_deg_per_h": self.bias_instability_deg_per_h,
            "rate_random_walk_rad_s_per_sqrt_s": self.rate_random_walk_rad_s_per_sqrt_s,
            "grade": self.grade,
        }


def _local_slopes(log_tau: FloatArray, log_dev: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Segment slopes (between neighbours) and each point's local slope (their mean)."""
    seg = np.diff(log_dev) / np.diff(log_tau)
    if seg.size == 0:
        return seg, np.full(log_tau.size, np.nan)
    left = np.concatenate([[seg[0]], seg])
    right = np.concatenate([seg, [seg[-1]]])
    return seg, 0.5 * (left + right)


def fit_ieee952(curve: AllanCurve) -> NoiseFit:
    """N, B and K of an Allan curve; see the module docstring for the rules."""
    ok = curve.reliable
    tau, dev = curve.tau_s[ok], curve.adev[ok]
    if tau.size < 2:
        return NoiseFit(None, None, None)
    lt, ld = np.log(tau), np.log(dev)
    seg, local = _local_slopes(lt, ld)

    n_value, n_range = None, None
    white = np.abs(local + 0.5) <= SLOPE_TOL
    if np.count_nonzero(white) >= MIN_REGION_POINTS:
        # log sigma = log N - (1/2) log tau: the line's value at tau = 1 s is N.
        n_value = float(np.exp(np.mean(ld[white] + 0.5 * lt[white])))
        n_range = (float(tau[white].min()), float(tau[white].max()))

    k_value, k_range = None, None
    walk = np.abs(local - 0.5) <= SLOPE_TOL
    if n_range is not None:
        walk &= tau > n_range[0]  # a random walk shows beyond the white noise, not before
    if np.count_nonzero(walk) >= MIN_REGION_POINTS:
        # log sigma = log K + (1/2) log(tau / 3): the line's value at tau = 3 s is K.
        k_value = float(np.exp(np.mean(ld[walk] - 0.5 * (lt[walk] - math.log(3.0)))))
        k_range = (float(tau[walk].min()), float(tau[walk].max()))

    b_value, b_tau = None, None
    # Floor candidates: points the curve arrives at flattened (not on a -1/2 descent),
    # beyond the start of the -1/2 region where there is one: below it the curve flattens
    # for another reason (the trackers' bandwidth makes short-tau noise correlated).
    flat = np.concatenate([[False], seg >= -0.5 + FLOOR_RISE])
    if n_range is not None:
        flat &= tau > n_range[0]
    if flat.any():
        i = int(np.flatnonzero(flat)[np.argmin(dev[flat])])
        b_value = float(dev[i] / BIAS_INSTABILITY_FACTOR)
        b_tau = float(tau[i])
    return NoiseFit(n_value, b_value, k_value, n_range, b_tau, k_range)


def curve_dict(curve: AllanCurve) -> dict[str, list[float] | list[int]]:
    """``tau_s``, ``adev_rad_s`` and ``count`` of a curve, JSON-ready."""
    return {
        "tau_s": [float(t) for t in curve.tau_s],
        "adev_rad_s": [float(a) for a in curve.adev],
        "count": [int(c) for c in curve.count],
    }
